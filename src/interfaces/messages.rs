//! The messages baryon publishes, as serde types in field order, and their
//! CDR bytes through `cdr-encoding` — the one encoder of every path (Zenoh,
//! MCAP, and RustDDS, which serialises the same types through serde).

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

/// Encapsulation header of little-endian plain CDR (XCDR1, as ROS 2's Fast DDS
/// and rmw_zenoh write it); alignment counts from the byte after it.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// Bytes that are not a CDR message of the expected type.
#[derive(Debug, thiserror::Error)]
pub enum CdrError {
    /// Shorter than the encapsulation header.
    #[error("CDR message truncated at byte {0}")]
    Truncated(usize),
    /// Not little-endian plain CDR.
    #[error("unsupported CDR encapsulation {0:02x?}")]
    Encapsulation([u8; 4]),
    /// The body does not decode.
    #[error("CDR body: {0}")]
    Body(String),
}

/// A message type with a known ROS 2 definition.
pub trait RosMessage: Serialize + DeserializeOwned {
    /// Full ROS 2 type name, e.g. `std_msgs/msg/Float64`.
    const TYPE: &'static str;
    /// The CDR bytes of the message, encapsulation header included.
    fn to_cdr(&self) -> Vec<u8> {
        let body = cdr_encoding::to_vec::<Self, byteorder::LittleEndian>(self)
            .expect("messages of plain fields always encode");
        let mut out = Vec::with_capacity(body.len() + 4);
        out.extend_from_slice(&CDR_LE_HEADER);
        out.extend_from_slice(&body);
        out
    }
    /// Decodes CDR bytes (header included).
    fn from_cdr(b: &[u8]) -> Result<Self, CdrError> {
        let h: [u8; 4] = b
            .get(..4)
            .and_then(|h| h.try_into().ok())
            .ok_or(CdrError::Truncated(b.len()))?;
        if h != CDR_LE_HEADER {
            return Err(CdrError::Encapsulation(h));
        }
        cdr_encoding::from_bytes::<Self, byteorder::LittleEndian>(&b[4..])
            .map(|(m, _)| m)
            .map_err(|e| CdrError::Body(e.to_string()))
    }
}

/// `builtin_interfaces/msg/Time`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Time {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds, in [0, 1e9).
    pub nanosec: u32,
}

impl Time {
    /// The time of `seconds` (≥ 0).
    pub fn from_secs_f64(seconds: f64) -> Self {
        let s = seconds.max(0.0);
        let sec = s.floor();
        let nanosec = ((s - sec) * 1e9).round().min(999_999_999.0) as u32;
        Time {
            sec: sec.min(i32::MAX as f64) as i32,
            nanosec,
        }
    }
    /// Seconds as f64.
    pub fn as_secs_f64(&self) -> f64 {
        self.sec as f64 + self.nanosec as f64 * 1e-9
    }
}

impl RosMessage for Time {
    const TYPE: &'static str = "builtin_interfaces/msg/Time";
}

/// `std_msgs/msg/Header`.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Header {
    /// Time stamp.
    pub stamp: Time,
    /// Frame of the data.
    pub frame_id: String,
}

impl RosMessage for Header {
    const TYPE: &'static str = "std_msgs/msg/Header";
}

/// `std_msgs/msg/Float64`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Float64 {
    /// The value.
    pub data: f64,
}

impl RosMessage for Float64 {
    const TYPE: &'static str = "std_msgs/msg/Float64";
}

/// `std_msgs/msg/String`.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct StringMsg {
    /// The text.
    pub data: String,
}

impl RosMessage for StringMsg {
    const TYPE: &'static str = "std_msgs/msg/String";
}

/// `rosgraph_msgs/msg/Clock`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Clock {
    /// The simulated time.
    pub clock: Time,
}

impl RosMessage for Clock {
    const TYPE: &'static str = "rosgraph_msgs/msg/Clock";
}

/// `sensor_msgs/msg/PointField`.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct PointField {
    /// Field name, e.g. `x`.
    pub name: String,
    /// Byte offset in the point.
    pub offset: u32,
    /// Datatype constant (7 = FLOAT32).
    pub datatype: u8,
    /// Elements in the field.
    pub count: u32,
}

/// PointField datatype FLOAT32.
pub const FLOAT32: u8 = 7;

impl RosMessage for PointField {
    const TYPE: &'static str = "sensor_msgs/msg/PointField";
}

/// `sensor_msgs/msg/PointCloud2`.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct PointCloud2 {
    /// Stamp and frame.
    pub header: Header,
    /// 1 for an unordered cloud.
    pub height: u32,
    /// Number of points.
    pub width: u32,
    /// Layout of one point.
    pub fields: Vec<PointField>,
    /// Always false here (little-endian data).
    pub is_bigendian: bool,
    /// Bytes per point.
    pub point_step: u32,
    /// Bytes per row (= width × point_step).
    pub row_step: u32,
    /// The points.
    #[serde(with = "serde_bytes")]
    pub data: Vec<u8>,
    /// True when no point has a NaN field.
    pub is_dense: bool,
}

impl PointCloud2 {
    /// An unordered cloud of little-endian float32 fields named `names`, from
    /// `values` holding `names.len()` floats per point.
    pub fn from_f32(header: Header, names: &[&str], values: &[f32]) -> Self {
        let k = names.len();
        assert!(k > 0 && values.len().is_multiple_of(k));
        let n = values.len() / k;
        let fields = names
            .iter()
            .enumerate()
            .map(|(i, nm)| PointField {
                name: nm.to_string(),
                offset: 4 * i as u32,
                datatype: FLOAT32,
                count: 1,
            })
            .collect();
        let mut data = Vec::with_capacity(values.len() * 4);
        for v in values {
            data.extend_from_slice(&v.to_le_bytes());
        }
        PointCloud2 {
            header,
            height: 1,
            width: n as u32,
            fields,
            is_bigendian: false,
            point_step: 4 * k as u32,
            row_step: 4 * (k * n) as u32,
            data,
            // "True if there are no invalid points": a NaN field (a star
            // without a metallicity) makes its point invalid.
            is_dense: !values.iter().any(|v| v.is_nan()),
        }
    }

    /// The float32 values of field `name`, one per point.
    pub fn field_f32(&self, name: &str) -> Option<Vec<f32>> {
        let f = self.fields.iter().find(|f| f.name == name)?;
        let step = self.point_step as usize;
        Some(
            (0..self.width as usize * self.height as usize)
                .map(|i| {
                    let o = i * step + f.offset as usize;
                    f32::from_le_bytes(self.data[o..o + 4].try_into().expect("4 bytes"))
                })
                .collect(),
        )
    }
}

impl RosMessage for PointCloud2 {
    const TYPE: &'static str = "sensor_msgs/msg/PointCloud2";
}

/// `baryon_msgs/msg/GalaxyStats` (see `msgs/msg/GalaxyStats.msg` for units).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GalaxyStats {
    /// Simulated time [Myr].
    pub t_myr: f64,
    /// Steps taken.
    pub step: u64,
    /// Particles of every species.
    pub n_particles: u64,
    /// Particles kicked in the last step.
    pub n_active: u64,
    /// Shortest time step in use [Myr].
    pub dt_min_myr: f64,
    /// Gas mass [M☉].
    pub gas_mass_msun: f64,
    /// Mass of all stars [M☉].
    pub star_mass_msun: f64,
    /// Mass of stars formed in the run [M☉].
    pub new_star_mass_msun: f64,
    /// Star formation rate over 10 Myr [M☉/yr].
    pub sfr_msun_per_yr: f64,
    /// H2 mass fraction of gas hydrogen.
    pub h2_fraction: f64,
    /// Gas mass fraction below 1000 K.
    pub cold_fraction: f64,
    /// Kinetic energy [1e10 M☉ (km/s)²].
    pub e_kin: f64,
    /// Potential energy [1e10 M☉ (km/s)²].
    pub e_pot: f64,
    /// Thermal energy of the gas [1e10 M☉ (km/s)²].
    pub e_thermal: f64,
    /// Total energy [1e10 M☉ (km/s)²].
    pub e_tot: f64,
    /// Wall-clock time since the start [s].
    pub wall_s: f64,
    /// Run-time parameter names.
    pub parameter_names: Vec<String>,
    /// Their values.
    pub parameter_values: Vec<f64>,
}

impl RosMessage for GalaxyStats {
    const TYPE: &'static str = "baryon_msgs/msg/GalaxyStats";
}

/// `rcl_interfaces/msg/ParameterValue`: one of its typed fields set, `kind` saying which.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ParameterValue {
    /// 1 bool, 2 integer, 3 double (rcl_interfaces/msg/ParameterType).
    pub kind: u8,
    /// The value of a bool parameter.
    pub bool_value: bool,
    /// The value of an integer parameter.
    pub integer_value: i64,
    /// The value of a double parameter.
    pub double_value: f64,
    /// The value of a string parameter.
    pub string_value: String,
    /// The value of a byte-array parameter.
    pub byte_array_value: Vec<u8>,
    /// The value of a bool-array parameter.
    pub bool_array_value: Vec<bool>,
    /// The value of an integer-array parameter.
    pub integer_array_value: Vec<i64>,
    /// The value of a double-array parameter.
    pub double_array_value: Vec<f64>,
    /// The value of a string-array parameter.
    pub string_array_value: Vec<String>,
}

impl RosMessage for ParameterValue {
    const TYPE: &'static str = "rcl_interfaces/msg/ParameterValue";
}

/// `rcl_interfaces/msg/Parameter`: a name and its value.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Parameter {
    /// Parameter name.
    pub name: String,
    /// Its value.
    pub value: ParameterValue,
}

/// `rcl_interfaces/msg/ParameterEvent`: what `/parameter_events` carries.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ParameterEvent {
    /// When it happened (baryon: the simulated time at the clock scale).
    pub stamp: Time,
    /// Full name of the node.
    pub node: String,
    /// Parameters declared.
    pub new_parameters: Vec<Parameter>,
    /// Parameters changed.
    pub changed_parameters: Vec<Parameter>,
    /// Parameters removed.
    pub deleted_parameters: Vec<Parameter>,
}

impl RosMessage for ParameterEvent {
    const TYPE: &'static str = "rcl_interfaces/msg/ParameterEvent";
}

/// `baryon_msgs/msg/BranchComparison`: one row per variant of a branched run.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BranchComparison {
    /// Stamp (the simulated time at the clock scale) and frame.
    pub header: Header,
    /// The time the rows are taken at [Myr].
    pub t_myr: f64,
    /// The variants' names, base first.
    pub variant: Vec<String>,
    /// Star formation rates averaged over 10 Myr [M☉/yr].
    pub sfr_msun_per_yr: Vec<f64>,
    /// Gas masses [M☉].
    pub gas_mass_msun: Vec<f64>,
    /// H2 mass fractions of the gas hydrogen.
    pub h2_fraction: Vec<f64>,
    /// Mass fractions of gas below 1000 K.
    pub cold_fraction: Vec<f64>,
}

impl RosMessage for BranchComparison {
    const TYPE: &'static str = "baryon_msgs/msg/BranchComparison";
}

/// The request of `baryon_msgs/srv/Branch`: the variants to fork into.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BranchRequest {
    /// Each `[NAME:]KEY=VALUE[,KEY=VALUE...]`, as `baryon run --variant` takes it.
    pub variants: Vec<String>,
}

impl RosMessage for BranchRequest {
    const TYPE: &'static str = "baryon_msgs/srv/Branch_Request";
}

/// The response of `baryon_msgs/srv/Branch`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BranchResponse {
    /// The variants forked, by name.
    pub accepted: Vec<String>,
    /// The variants refused, each `SPEC: reason`.
    pub refused: Vec<String>,
    /// Step of the fork.
    pub step: u64,
    /// Simulated time of the fork [Myr].
    pub time_myr: f64,
}

impl RosMessage for BranchResponse {
    const TYPE: &'static str = "baryon_msgs/srv/Branch_Response";
}

/// Sample messages with every field set, for the interop tests
/// (`baryon interfaces samples`).
pub fn samples() -> Vec<(&'static str, Vec<u8>)> {
    let header = Header {
        stamp: Time {
            sec: 12,
            nanosec: 345_678_901,
        },
        frame_id: "galaxy".into(),
    };
    vec![
        (Float64::TYPE, Float64 { data: 1.25e-3 }.to_cdr()),
        (
            Clock::TYPE,
            Clock {
                clock: Time {
                    sec: 300,
                    nanosec: 5,
                },
            }
            .to_cdr(),
        ),
        (
            PointCloud2::TYPE,
            PointCloud2::from_f32(
                header,
                &["x", "y", "z", "mass"],
                &[1.0, 2.0, 3.0, 0.5, -1.0, -2.5, 0.25, 2.0],
            )
            .to_cdr(),
        ),
        (
            GalaxyStats::TYPE,
            GalaxyStats {
                t_myr: 12.5,
                step: 77,
                n_particles: 120_000,
                n_active: 3_000,
                dt_min_myr: 0.0625,
                gas_mass_msun: 8.6e9,
                star_mass_msun: 4.2e10,
                new_star_mass_msun: 1.5e8,
                sfr_msun_per_yr: 2.75,
                h2_fraction: 0.125,
                cold_fraction: 0.5,
                e_kin: 1.0e5,
                e_pot: -2.0e5,
                e_thermal: 2.5e4,
                e_tot: -0.75e5,
                wall_s: 33.0,
                parameter_names: vec!["gravity.opening_angle".into(), "live.publish_every".into()],
                parameter_values: vec![0.7, 1.0],
            }
            .to_cdr(),
        ),
        (
            ParameterEvent::TYPE,
            ParameterEvent {
                stamp: Time {
                    sec: 7,
                    nanosec: 250_000_000,
                },
                node: "/baryon/fb".into(),
                changed_parameters: vec![Parameter {
                    name: "gravity.opening_angle".into(),
                    value: ParameterValue {
                        kind: 3,
                        double_value: 0.5,
                        ..Default::default()
                    },
                }],
                ..Default::default()
            }
            .to_cdr(),
        ),
        (
            BranchComparison::TYPE,
            BranchComparison {
                header: Header {
                    stamp: Time {
                        sec: 100,
                        nanosec: 0,
                    },
                    frame_id: "galaxy".into(),
                },
                t_myr: 100.0,
                variant: vec!["base".into(), "no_h2".into()],
                sfr_msun_per_yr: vec![2.0, 1.5],
                gas_mass_msun: vec![8.5e9, 8.75e9],
                h2_fraction: vec![0.25, 0.0],
                cold_fraction: vec![0.5, 0.375],
            }
            .to_cdr(),
        ),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every sample decodes back to what was encoded.
    #[test]
    fn samples_round_trip() {
        let cloud = PointCloud2::from_f32(Header::default(), &["x", "y"], &[1.0, 2.0, 3.0, 4.0]);
        assert_eq!(PointCloud2::from_cdr(&cloud.to_cdr()).unwrap(), cloud);
        assert_eq!(cloud.field_f32("y").unwrap(), vec![2.0, 4.0]);
        for (ty, bytes) in samples() {
            let again = match ty {
                "std_msgs/msg/Float64" => Float64::from_cdr(&bytes).unwrap().to_cdr(),
                "rosgraph_msgs/msg/Clock" => Clock::from_cdr(&bytes).unwrap().to_cdr(),
                "sensor_msgs/msg/PointCloud2" => PointCloud2::from_cdr(&bytes).unwrap().to_cdr(),
                "baryon_msgs/msg/GalaxyStats" => GalaxyStats::from_cdr(&bytes).unwrap().to_cdr(),
                "rcl_interfaces/msg/ParameterEvent" => {
                    ParameterEvent::from_cdr(&bytes).unwrap().to_cdr()
                }
                "baryon_msgs/msg/BranchComparison" => {
                    BranchComparison::from_cdr(&bytes).unwrap().to_cdr()
                }
                _ => unreachable!(),
            };
            assert_eq!(again, bytes, "{ty}");
        }
        assert!(Float64::from_cdr(&[0, 1, 0, 0, 1]).is_err());
    }

    /// Time conversion keeps nanoseconds.
    #[test]
    fn time_from_seconds() {
        let t = Time::from_secs_f64(12.5);
        assert_eq!((t.sec, t.nanosec), (12, 500_000_000));
    }
}
