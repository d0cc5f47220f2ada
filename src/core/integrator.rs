//! KDK leapfrog (eqs. 3.14–3.16) with individual power-of-two time bins
//! (seed ch. 4 §1.2, §2.2).
//!
//! Time is an integer number of ticks; a particle in bin b takes steps of 2^b
//! ticks, bin [`MAX_BIN`] being the longest step `dt_max`. A particle may move to a
//! longer bin only at a tick that is a multiple of the new step (fig. 4.2), so every
//! step starts on a multiple of its own length and the bins stay nested. The
//! velocity stored between kicks is the half-step one; a kick at the end of a step
//! applies eq. 4.8, closing the old half step and opening the new one.

/// The longest-step bin: `dt_max` lasts 2^MAX_BIN ticks, so bins span 2^40.
pub const MAX_BIN: u8 = 40;

/// Number of ticks in a step of bin `bin`.
#[inline]
pub fn ticks(bin: u8) -> u64 {
    1u64 << bin
}

/// The integer timeline of a run.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TimeLine {
    /// Simulated time at tick 0 [internal time units].
    pub t_begin: f64,
    /// Longest step, the length of bin [`MAX_BIN`] [internal time units].
    pub dt_max: f64,
}

impl TimeLine {
    /// Duration of one tick [internal time units].
    #[inline]
    pub fn tick(&self) -> f64 {
        self.dt_max / ticks(MAX_BIN) as f64
    }

    /// Simulated time at integer time `ti` [internal time units].
    #[inline]
    pub fn time(&self, ti: u64) -> f64 {
        self.t_begin + ti as f64 * self.tick()
    }

    /// Step length of a bin [internal time units].
    #[inline]
    pub fn dt(&self, bin: u8) -> f64 {
        ticks(bin) as f64 * self.tick()
    }

    /// The longest bin whose step does not exceed `dt` (bin 0 when `dt` is shorter
    /// than every bin, [`MAX_BIN`] when longer or not finite).
    pub fn bin_for(&self, dt: f64) -> u8 {
        if dt.is_nan() || dt >= self.dt_max {
            return MAX_BIN;
        }
        let ratio = dt / self.dt_max;
        let b = MAX_BIN as f64 + ratio.log2().floor();
        if b <= 0.0 {
            0
        } else {
            // Guard against log2 rounding at exact powers of two.
            let mut b = b as u8;
            while b > 0 && self.dt(b) > dt {
                b -= 1;
            }
            b
        }
    }
}

/// The bin a particle at integer time `ti` (the end of its old step) may take,
/// given the bin its criterion asks for: shorter is always allowed; longer only
/// up to the longest bin whose step length divides `ti` (synchronisation, fig. 4.2).
pub fn allowed_bin(old: u8, wanted: u8, ti: u64) -> u8 {
    if wanted <= old {
        return wanted;
    }
    let mut b = wanted;
    while b > old && !ti.is_multiple_of(ticks(b)) {
        b -= 1;
    }
    b
}

/// The gravitational time-step criterion Δt = sqrt(2 η ε / |a|) (eq. 4.1).
#[inline]
pub fn gravity_dt(eta: f64, softening: f64, acc: f64) -> f64 {
    if acc > 0.0 {
        (2.0 * eta * softening / acc).sqrt()
    } else {
        f64::INFINITY
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// bin_for returns the longest bin not exceeding the requested step.
    #[test]
    fn bin_for_picks_longest_fitting_bin() {
        let tl = TimeLine {
            t_begin: 0.0,
            dt_max: 1.0,
        };
        assert_eq!(tl.bin_for(2.0), MAX_BIN);
        assert_eq!(tl.bin_for(1.0), MAX_BIN);
        assert_eq!(tl.bin_for(0.5), MAX_BIN - 1);
        assert_eq!(tl.bin_for(0.49), MAX_BIN - 2);
        assert_eq!(tl.bin_for(1e-30), 0);
        for dt in [0.3, 0.01, 1e-5, 1e-9] {
            let b = tl.bin_for(dt);
            assert!(tl.dt(b) <= dt && tl.dt(b + 1) > dt, "{dt} {b}");
        }
    }

    /// A longer bin is granted only where the new step starts on its own grid.
    #[test]
    fn longer_bins_wait_for_synchronisation() {
        assert_eq!(allowed_bin(3, 5, 8), 3);
        assert_eq!(allowed_bin(3, 5, 16), 4);
        assert_eq!(allowed_bin(3, 5, 32), 5);
        assert_eq!(allowed_bin(5, 2, 8), 2);
    }
}
