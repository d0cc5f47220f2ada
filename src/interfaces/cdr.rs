//! Little-endian CDR (XCDR1, as ROS 2's Fast DDS and rmw_zenoh write it):
//! a 4-byte encapsulation header `00 01 00 00`, then each primitive aligned to
//! its own size relative to the start of the body; strings as u32 length
//! (with the NUL) + bytes + NUL; sequences as u32 count + elements.

/// Encapsulation header of little-endian plain CDR.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// Writes one CDR message.
#[derive(Debug)]
pub struct CdrWriter {
    buf: Vec<u8>,
}

impl Default for CdrWriter {
    fn default() -> Self {
        Self::new()
    }
}

impl CdrWriter {
    /// A writer holding just the encapsulation header.
    pub fn new() -> Self {
        Self::with_capacity(64)
    }

    /// A writer with room for `n` body bytes.
    pub fn with_capacity(n: usize) -> Self {
        let mut buf = Vec::with_capacity(n + 4);
        buf.extend_from_slice(&CDR_LE_HEADER);
        Self { buf }
    }

    fn align(&mut self, n: usize) {
        let pos = self.buf.len() - 4;
        let pad = (n - pos % n) % n;
        self.buf.resize(self.buf.len() + pad, 0);
    }

    /// A bool as one byte.
    pub fn bool(&mut self, v: bool) {
        self.buf.push(v as u8);
    }
    /// A u8.
    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }
    /// An i32, aligned to 4.
    pub fn i32(&mut self, v: i32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// A u32, aligned to 4.
    pub fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// A u64, aligned to 8.
    pub fn u64(&mut self, v: u64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// An f64, aligned to 8.
    pub fn f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// A string: length with the terminating NUL, bytes, NUL.
    pub fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }
    /// A sequence length.
    pub fn seq_len(&mut self, n: usize) {
        self.u32(n as u32);
    }
    /// A `uint8[]`: length, then the bytes.
    pub fn bytes(&mut self, b: &[u8]) {
        self.u32(b.len() as u32);
        self.buf.extend_from_slice(b);
    }
    /// A `float64[]`.
    pub fn f64_seq(&mut self, v: &[f64]) {
        self.seq_len(v.len());
        for &x in v {
            self.f64(x);
        }
    }
    /// A `string[]`.
    pub fn string_seq(&mut self, v: &[String]) {
        self.seq_len(v.len());
        for s in v {
            self.string(s);
        }
    }
    /// The finished message, header included.
    pub fn finish(self) -> Vec<u8> {
        self.buf
    }
}

/// A CDR decoding failure.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CdrError {
    /// The buffer ended early.
    #[error("CDR message truncated at byte {0}")]
    Truncated(usize),
    /// Not a little-endian plain CDR encapsulation.
    #[error("unsupported CDR encapsulation {0:02x?}")]
    Encapsulation([u8; 4]),
    /// A string is not valid UTF-8 or lacks its NUL.
    #[error("bad CDR string at byte {0}")]
    BadString(usize),
}

/// Reads one CDR message.
#[derive(Debug)]
pub struct CdrReader<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl<'a> CdrReader<'a> {
    /// A reader past the encapsulation header (little-endian plain CDR only).
    pub fn new(buf: &'a [u8]) -> Result<Self, CdrError> {
        if buf.len() < 4 {
            return Err(CdrError::Truncated(buf.len()));
        }
        let h = [buf[0], buf[1], buf[2], buf[3]];
        if h[0] != 0 || h[1] != 1 {
            return Err(CdrError::Encapsulation(h));
        }
        Ok(Self { buf, pos: 4 })
    }

    fn take(&mut self, n: usize, align: usize) -> Result<&'a [u8], CdrError> {
        let body = self.pos - 4;
        self.pos += (align - body % align) % align;
        let end = self.pos + n;
        if end > self.buf.len() {
            return Err(CdrError::Truncated(self.pos));
        }
        let s = &self.buf[self.pos..end];
        self.pos = end;
        Ok(s)
    }

    /// A bool.
    pub fn bool(&mut self) -> Result<bool, CdrError> {
        Ok(self.take(1, 1)?[0] != 0)
    }
    /// A u8.
    pub fn u8(&mut self) -> Result<u8, CdrError> {
        Ok(self.take(1, 1)?[0])
    }
    /// An i32.
    pub fn i32(&mut self) -> Result<i32, CdrError> {
        Ok(i32::from_le_bytes(
            self.take(4, 4)?.try_into().expect("4 bytes"),
        ))
    }
    /// A u32.
    pub fn u32(&mut self) -> Result<u32, CdrError> {
        Ok(u32::from_le_bytes(
            self.take(4, 4)?.try_into().expect("4 bytes"),
        ))
    }
    /// A u64.
    pub fn u64(&mut self) -> Result<u64, CdrError> {
        Ok(u64::from_le_bytes(
            self.take(8, 8)?.try_into().expect("8 bytes"),
        ))
    }
    /// An f64.
    pub fn f64(&mut self) -> Result<f64, CdrError> {
        Ok(f64::from_le_bytes(
            self.take(8, 8)?.try_into().expect("8 bytes"),
        ))
    }
    /// A string.
    pub fn string(&mut self) -> Result<String, CdrError> {
        let n = self.u32()? as usize;
        let at = self.pos;
        let b = self.take(n, 1)?;
        match b.split_last() {
            Some((0, s)) => String::from_utf8(s.to_vec()).map_err(|_| CdrError::BadString(at)),
            None => Ok(String::new()),
            _ => Err(CdrError::BadString(at)),
        }
    }
    /// A `uint8[]`.
    pub fn bytes(&mut self) -> Result<Vec<u8>, CdrError> {
        let n = self.u32()? as usize;
        Ok(self.take(n, 1)?.to_vec())
    }
    /// A `float64[]`.
    pub fn f64_seq(&mut self) -> Result<Vec<f64>, CdrError> {
        let n = self.u32()? as usize;
        (0..n).map(|_| self.f64()).collect()
    }
    /// A `string[]`.
    pub fn string_seq(&mut self) -> Result<Vec<String>, CdrError> {
        let n = self.u32()? as usize;
        (0..n).map(|_| self.string()).collect()
    }
}
