//! The kernels that evaluate one target against its interaction lists, one
//! file per instruction set (`avx2.rs`: AVX2 + FMA intrinsics; `portable.rs`:
//! plain lanes the compiler vectorises), picked at run time, with MXCSR
//! flush-to-zero while they run.

#[cfg(target_arch = "x86_64")]
pub mod avx2;
mod portable;
#[cfg(test)]
mod tests;

use super::lists::Lists;
#[cfg(target_arch = "x86_64")]
use avx2::eval_target_avx2;
#[cfg(target_arch = "x86_64")]
use portable::eval_target_avx2_portable;
use portable::eval_target_generic;

/// Sets the flush-to-zero and denormals-are-zero bits of MXCSR while alive and
/// restores the caller's value on drop. The f32 kernels meet denormals in real
/// data (products of small masses and large distances), and each one costs a
/// microcode assist: with the bits set the evaluation ran 5.7× faster (1.5e8 →
/// 8.3e8 interactions/s on one core) for contributions below 1e-38 that do not
/// matter at f32 precision. Deterministic: the same bits on every thread.
pub(crate) struct FlushDenormals {
    #[cfg(target_arch = "x86_64")]
    pub(crate) saved: u32,
}

impl FlushDenormals {
    #[inline]
    pub(crate) fn new() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            let mut saved: u32 = 0;
            // SAFETY: stmxcsr/ldmxcsr only read and write the SSE control register
            // through a local variable.
            unsafe {
                std::arch::asm!("stmxcsr [{}]", in(reg) &mut saved, options(nostack));
                let set = saved | 0x8040;
                std::arch::asm!("ldmxcsr [{}]", in(reg) &set, options(nostack, readonly));
            }
            Self { saved }
        }
        #[cfg(not(target_arch = "x86_64"))]
        Self {}
    }
}

impl Drop for FlushDenormals {
    #[inline]
    fn drop(&mut self) {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: restores the value saved in `new`.
        unsafe {
            std::arch::asm!("ldmxcsr [{}]", in(reg) &self.saved, options(nostack, readonly));
        }
    }
}

/// Forces the portable kernels (for the bench's side-by-side of the two).
pub(crate) static PORTABLE: std::sync::atomic::AtomicBool =
    std::sync::atomic::AtomicBool::new(false);

/// Uses the portable kernels (1/√ by square root and division, vectorised by
/// the compiler for AVX2 where the CPU has it) instead of the AVX2 + FMA ones
/// when `on`: the gravity bench times both in alternating windows.
#[doc(hidden)]
pub fn use_portable_kernels(on: bool) {
    PORTABLE.store(on, std::sync::atomic::Ordering::Relaxed);
}

/// Evaluates one target against the four lists of each of `lists` (all
/// padded), in that order, picking the widest vector unit available at run
/// time: [a, φ]; without `potential` the AVX2 kernels skip φ (a quarter of
/// a softened pair's work) and φ is 0, the accelerations the same bits.
pub(crate) fn eval_target(t: [f32; 3], lists: &[&Lists], h: f32, potential: bool) -> [f64; 4] {
    #[cfg(target_arch = "x86_64")]
    if !PORTABLE.load(std::sync::atomic::Ordering::Relaxed) {
        // AVX2 first: on these Xeons the 512-bit divide and square root are
        // slower per lane than two 256-bit ones (measured 1.4e9 vs 8e8 cell
        // interactions/s on one core).
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the CPU supports the features the function is compiled for.
            return if potential {
                unsafe { eval_target_avx2::<true>(t, lists, h) }
            } else {
                unsafe { eval_target_avx2::<false>(t, lists, h) }
            };
        }
    }
    #[cfg(target_arch = "x86_64")]
    // SAFETY: as above.
    let r = if std::arch::is_x86_feature_detected!("avx2") {
        unsafe { eval_target_avx2_portable(t, lists, h) }
    } else {
        eval_target_generic(t, lists, h)
    };
    #[cfg(not(target_arch = "x86_64"))]
    let r = eval_target_generic(t, lists, h);
    // The portable kernels always sum φ.
    [r[0], r[1], r[2], if potential { r[3] } else { 0.0 }]
}
