//! Particle storage: one struct of arrays, species stored as contiguous blocks.
//!
//! As in GADGET-2 (seed fig. 4.3) the particles are kept by type — gas, dark matter,
//! disc stars, bulge stars, new stars — each type a contiguous block of every array,
//! and inside each block in space-filling-curve (Morton) order, so that the tree
//! build and the walks read memory almost sequentially. New stars go to the end,
//! which is their block. Fields carry internal units (see [`crate::core::units`]).

use glam::DVec3;

/// Applies a closure to each field of a [`StarFields`] (one argument: `&mut`
/// field) or to each field pair of two (`&mut` field of the first, `&` of the
/// second): the one list of the star fields.
macro_rules! star_fields {
    ($a:expr, |$f:ident| $body:expr) => {
        star_fields!(@each $a, |$f| $body; birth_time, metallicity)
    };
    ($a:expr, $b:expr, |$o:ident, $f:ident| $body:expr) => {
        star_fields!(@pair $a, $b, |$o, $f| $body; birth_time, metallicity)
    };
    (@each $a:expr, |$f:ident| $body:expr; $($name:ident),*) => {
        $({ let $f = &mut $a.$name; $body; })*
    };
    (@pair $a:expr, $b:expr, |$o:ident, $f:ident| $body:expr; $($name:ident),*) => {
        $({ let $o = &mut $a.$name; let $f = &$b.$name; $body; })*
    };
}

/// As [`star_fields!`], for the fields of a [`GasFields`].
macro_rules! gas_fields {
    ($a:expr, |$f:ident| $body:expr) => {
        star_fields!(@each $a, |$f| $body; entropy, da_dt, rho, h, f_grad, div_v, curl_v,
            grad_rho, balsara, v_sig_max, n_ngb, metallicity, h2_fraction, initial_mass,
            cooling_off_until, decoupled_until)
    };
    ($a:expr, $b:expr, |$o:ident, $f:ident| $body:expr) => {
        star_fields!(@pair $a, $b, |$o, $f| $body; entropy, da_dt, rho, h, f_grad, div_v,
            curl_v, grad_rho, balsara, v_sig_max, n_ngb, metallicity, h2_fraction,
            initial_mass, cooling_off_until, decoupled_until)
    };
}

/// As [`star_fields!`], for the per-particle arrays of [`Particles`] (every
/// species).
macro_rules! particle_fields {
    ($a:expr, |$f:ident| $body:expr) => {
        star_fields!(@each $a, |$f| $body; id, mass, pos, vel, acc, pot, time_bin, ti_begin,
            ti_end, grav_cost)
    };
    ($a:expr, $b:expr, |$o:ident, $f:ident| $body:expr) => {
        star_fields!(@pair $a, $b, |$o, $f| $body; id, mass, pos, vel, acc, pot, time_bin,
            ti_begin, ti_end, grav_cost)
    };
}

/// The particle types, in storage order.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
pub enum Species {
    /// SPH gas particles.
    Gas = 0,
    /// Dark-matter halo particles.
    DarkMatter = 1,
    /// Stellar disc particles present in the initial conditions.
    Disc = 2,
    /// Stellar bulge particles present in the initial conditions.
    Bulge = 3,
    /// Stars formed during the run.
    NewStars = 4,
}

impl Species {
    /// Every species, in storage order.
    pub const ALL: [Species; 5] = [
        Species::Gas,
        Species::DarkMatter,
        Species::Disc,
        Species::Bulge,
        Species::NewStars,
    ];

    /// Lower-case name used in configs and output files.
    pub fn name(self) -> &'static str {
        match self {
            Species::Gas => "gas",
            Species::DarkMatter => "dark_matter",
            Species::Disc => "disc",
            Species::Bulge => "bulge",
            Species::NewStars => "new_stars",
        }
    }
}

/// All particles of a run, as a struct of arrays with species in contiguous blocks.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Particles {
    /// Number of particles of each species, indexed by `Species as usize`.
    counts: [usize; 5],
    /// Unique particle identifier (kept through reordering and restarts).
    pub id: Vec<u64>,
    /// Mass [1e10 M☉].
    pub mass: Vec<f64>,
    /// Position [kpc].
    pub pos: Vec<DVec3>,
    /// Velocity [km/s]; between kicks this is the half-step velocity of the KDK scheme.
    pub vel: Vec<DVec3>,
    /// Acceleration from the last force computation of the particle [km/s per internal time unit].
    pub acc: Vec<DVec3>,
    /// Gravitational potential per unit mass at the last force computation [(km/s)²].
    pub pot: Vec<f64>,
    /// Power-of-two time bin: the step lasts 2^bin integer ticks.
    pub time_bin: Vec<u8>,
    /// Integer time at which the particle's current step began [ticks].
    pub ti_begin: Vec<u64>,
    /// Integer time at which the current step ends [ticks]: `ti_begin + 2^time_bin`,
    /// or earlier when the time-step limiter woke the particle up.
    pub ti_end: Vec<u64>,
    /// Interactions of the particle's last gravity computation on its own
    /// rank (GADGET-2's `GravCost`): the work that cuts the domains.
    pub grav_cost: Vec<u32>,
    /// The SPH state of the gas block (index i is particle i, for i < the gas count).
    pub gas: GasFields,
    /// The state of the new-star block (index k is particle `range(NewStars).start + k`).
    pub stars: StarFields,
}

/// State of the stars formed during the run, one entry per particle of the
/// new-star block.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StarFields {
    /// Simulated time of birth [internal time units].
    pub birth_time: Vec<f64>,
    /// Metallicity [Fe/H] inherited from the parent gas.
    pub metallicity: Vec<f64>,
}

impl StarFields {
    fn permute(&mut self, perm: &[usize]) {
        star_fields!(self, |f| gather(f, perm));
    }

    /// The entries at `idx` (block indices), in that order.
    fn select(&self, idx: &[usize]) -> Self {
        let mut out = Self::default();
        star_fields!(out, self, |o, f| *o = idx.iter().map(|&i| f[i]).collect());
        out
    }

    /// Appends `other`'s entries after these.
    fn append(&mut self, other: &Self) {
        star_fields!(self, other, |o, f| o.extend_from_slice(f));
    }
}

/// SPH state of the gas particles, one entry per particle of the gas block.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GasFields {
    /// Entropic function A = P / ρ^γ at the middle of the current step, like the
    /// velocity [(km/s)² (1e10 M☉/kpc³)^(1−γ)].
    pub entropy: Vec<f64>,
    /// dA/dt from the last force computation [entropy units per internal time unit].
    pub da_dt: Vec<f64>,
    /// Density at the start of the current step [1e10 M☉/kpc³].
    pub rho: Vec<f64>,
    /// Smoothing length (kernel support) at the start of the current step [kpc].
    pub h: Vec<f64>,
    /// grad-h correction f (eq. 3.40).
    pub f_grad: Vec<f64>,
    /// Velocity divergence ∇·v [km/s/kpc].
    pub div_v: Vec<f64>,
    /// Magnitude of the velocity curl |∇×v| [km/s/kpc].
    pub curl_v: Vec<f64>,
    /// Density gradient ∇ρ (eq. 4.39) [1e10 M☉/kpc⁴].
    pub grad_rho: Vec<DVec3>,
    /// Balsara factor in [0, 1].
    pub balsara: Vec<f64>,
    /// Largest signal velocity with a neighbour [km/s].
    pub v_sig_max: Vec<f64>,
    /// Number of neighbours inside h (itself included).
    pub n_ngb: Vec<u32>,
    /// Metallicity [Fe/H] (log10 of the iron abundance relative to solar).
    pub metallicity: Vec<f64>,
    /// Mass fraction of the hydrogen in H2, in [0, 1].
    pub h2_fraction: Vec<f64>,
    /// Mass the particle started the run with [1e10 M☉] (stars spawn a fixed fraction of it).
    pub initial_mass: Vec<f64>,
    /// Cooling is off until this time (thermal feedback) [internal time units].
    pub cooling_off_until: Vec<f64>,
    /// Decoupled from hydro forces until this time (decoupled kinetic feedback) [internal time units].
    pub decoupled_until: Vec<f64>,
}

impl GasFields {
    fn insert(&mut self, at: usize, entropy: f64, h: f64) {
        self.entropy.insert(at, entropy);
        self.da_dt.insert(at, 0.0);
        self.rho.insert(at, 0.0);
        self.h.insert(at, h);
        self.f_grad.insert(at, 1.0);
        self.div_v.insert(at, 0.0);
        self.curl_v.insert(at, 0.0);
        self.grad_rho.insert(at, DVec3::ZERO);
        self.balsara.insert(at, 1.0);
        self.v_sig_max.insert(at, 0.0);
        self.n_ngb.insert(at, 0);
        self.metallicity.insert(at, 0.0);
        self.h2_fraction.insert(at, 0.0);
        self.initial_mass.insert(at, f64::NAN);
        self.cooling_off_until.insert(at, f64::NEG_INFINITY);
        self.decoupled_until.insert(at, f64::NEG_INFINITY);
    }

    fn permute(&mut self, perm: &[usize]) {
        gas_fields!(self, |f| gather(f, perm));
    }

    /// The entries at `idx` (gas indices), in that order.
    fn select(&self, idx: &[usize]) -> Self {
        let mut out = Self::default();
        gas_fields!(out, self, |o, f| *o = idx.iter().map(|&i| f[i]).collect());
        out
    }

    /// Appends `other`'s entries after these.
    fn append(&mut self, other: &Self) {
        gas_fields!(self, other, |o, f| o.extend_from_slice(f));
    }
}

/// Rearranges `v` so that new element k is old element `perm[k]`.
fn gather<T: Copy + Send + Sync>(v: &mut Vec<T>, perm: &[usize]) {
    use rayon::prelude::*;
    // Element-wise, so parallel gives the same array; a whole-set
    // permutation (a conversion of gas into stars, a re-sort along the
    // curve) is otherwise a serial pass over every field.
    let out: Vec<T> = if perm.len() >= 4096 {
        perm.par_iter().map(|&i| v[i]).collect()
    } else {
        perm.iter().map(|&i| v[i]).collect()
    };
    *v = out;
}

impl Particles {
    /// An empty set.
    pub fn new() -> Self {
        Self::default()
    }

    /// Total number of particles.
    pub fn len(&self) -> usize {
        self.id.len()
    }

    /// True when there are no particles at all.
    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }

    /// Number of particles of one species.
    pub fn count(&self, s: Species) -> usize {
        self.counts[s as usize]
    }

    /// Index range of one species' block.
    pub fn range(&self, s: Species) -> std::ops::Range<usize> {
        let start: usize = self.counts[..s as usize].iter().sum();
        start..start + self.counts[s as usize]
    }

    /// Indices of every particle of the given species, species by species.
    pub fn indices_of<'a>(&'a self, species: &'a [Species]) -> impl Iterator<Item = usize> + 'a {
        species.iter().flat_map(|&s| self.range(s))
    }

    /// Positions [kpc] and masses [1e10 M☉] of the particles at `indices`.
    pub fn positions_and_masses(
        &self,
        indices: impl IntoIterator<Item = usize>,
    ) -> (Vec<DVec3>, Vec<f64>) {
        indices
            .into_iter()
            .map(|i| (self.pos[i], self.mass[i]))
            .unzip()
    }

    /// Species of the particle at `index`.
    pub fn species_of(&self, index: usize) -> Species {
        let mut end = 0;
        for s in Species::ALL {
            end += self.counts[s as usize];
            if index < end {
                return s;
            }
        }
        panic!("particle index {index} out of range {}", self.len());
    }

    /// Appends one particle to the block of its species, keeping blocks contiguous.
    ///
    /// Appending to the last non-empty block (the usual case while building
    /// initial conditions species by species, or adding new stars) is O(1).
    pub fn push(&mut self, s: Species, id: u64, mass: f64, pos: DVec3, vel: DVec3) {
        assert!(s != Species::Gas, "gas particles are added with push_gas");
        assert!(
            s != Species::NewStars,
            "new stars are added with push_new_star"
        );
        self.insert(s, id, mass, pos, vel);
    }

    /// Appends one gas particle with entropy A and a first guess of its smoothing
    /// length [kpc].
    pub fn push_gas(&mut self, id: u64, mass: f64, pos: DVec3, vel: DVec3, entropy: f64, h: f64) {
        let at = self.count(Species::Gas);
        self.gas.insert(at, entropy, h);
        self.gas.initial_mass[at] = mass;
        self.insert(Species::Gas, id, mass, pos, vel);
    }

    /// Appends one star formed at `birth_time` [internal time units] from gas of
    /// metallicity `feh` [Fe/H] to the new-star block (the last block: O(1)).
    pub fn push_new_star(
        &mut self,
        id: u64,
        mass: f64,
        pos: DVec3,
        vel: DVec3,
        birth_time: f64,
        feh: f64,
    ) {
        self.stars.birth_time.push(birth_time);
        self.stars.metallicity.push(feh);
        self.insert(Species::NewStars, id, mass, pos, vel);
    }

    /// Turns the gas particles at `which` (ascending gas indices) into new stars
    /// born at `birth_time` [internal], keeping their mass, position and velocity;
    /// they go to the end of the new-star block in that order. Returns the
    /// permutation applied: new index k holds old particle `perm[k]`.
    pub fn convert_gas_to_stars(&mut self, which: &[usize], birth_time: f64) -> Vec<usize> {
        let ng = self.count(Species::Gas);
        let mut gone = vec![false; ng];
        for &i in which {
            assert!(i < ng && !gone[i], "gas index {i} twice or out of range");
            gone[i] = true;
        }
        let mut perm: Vec<usize> = (0..ng).filter(|&i| !gone[i]).collect();
        perm.extend(ng..self.len());
        perm.extend_from_slice(which);
        for &i in which {
            self.stars.birth_time.push(birth_time);
            self.stars.metallicity.push(self.gas.metallicity[i]);
        }
        let kept = ng - which.len();
        self.gas.permute(&perm[..kept]);
        particle_fields!(self, |f| gather(f, &perm));
        self.counts[Species::Gas as usize] = kept;
        self.counts[Species::NewStars as usize] += which.len();
        perm
    }

    /// Age of every new star at time `t` [internal time units], in block order.
    pub fn star_ages(&self, t: f64) -> impl Iterator<Item = f64> + '_ {
        self.stars.birth_time.iter().map(move |&b| t - b)
    }

    fn insert(&mut self, s: Species, id: u64, mass: f64, pos: DVec3, vel: DVec3) {
        let at = self.range(s).end;
        self.id.insert(at, id);
        self.mass.insert(at, mass);
        self.pos.insert(at, pos);
        self.vel.insert(at, vel);
        self.acc.insert(at, DVec3::ZERO);
        self.pot.insert(at, 0.0);
        self.time_bin.insert(at, 0);
        self.ti_begin.insert(at, 0);
        self.ti_end.insert(at, 0);
        self.grav_cost.insert(at, 0);
        self.counts[s as usize] += 1;
    }

    /// The particles at `idx` (ascending indices), every field kept, in their
    /// species blocks (a rank's share of a domain decomposition).
    pub fn select(&self, idx: &[usize]) -> Particles {
        debug_assert!(idx.windows(2).all(|w| w[0] < w[1]), "indices not ascending");
        let ng = self.count(Species::Gas);
        let stars = self.range(Species::NewStars);
        let mut out = Particles::default();
        for s in Species::ALL {
            let r = self.range(s);
            out.counts[s as usize] = idx.iter().filter(|&&i| r.contains(&i)).count();
        }
        let n_gas = out.counts[Species::Gas as usize];
        out.gas = self.gas.select(&idx[..n_gas]);
        let first_star = idx.len() - out.counts[Species::NewStars as usize];
        let star_idx: Vec<usize> = idx[first_star..].iter().map(|&i| i - stars.start).collect();
        out.stars = self.stars.select(&star_idx);
        debug_assert!(idx[..n_gas].iter().all(|&i| i < ng));
        particle_fields!(out, self, |o, f| *o = idx.iter().map(|&i| f[i]).collect());
        out
    }

    /// The particles of `parts` in one set: species block by species block,
    /// each block the parts' blocks in order (the receiving side of a migration).
    pub fn concat(parts: &[Particles]) -> Particles {
        let mut out = Particles::default();
        for part in parts {
            out.gas.append(&part.gas);
            out.stars.append(&part.stars);
        }
        for s in Species::ALL {
            for part in parts {
                let r = part.range(s);
                particle_fields!(out, part, |o, f| o.extend_from_slice(&f[r.clone()]));
                out.counts[s as usize] += r.len();
            }
        }
        out
    }

    /// Total mass [1e10 M☉].
    pub fn total_mass(&self) -> f64 {
        self.mass.iter().sum()
    }

    /// Reorders the particles of each species block by the given keys (ties by
    /// current position in the block), keeping the blocks where they are.
    pub fn sort_blocks_by_key(&mut self, keys: &[u64]) {
        assert_eq!(keys.len(), self.len());
        let mut perm: Vec<usize> = (0..self.len()).collect();
        for s in Species::ALL {
            let r = self.range(s);
            perm[r].sort_unstable_by_key(|&i| (keys[i], i));
        }
        self.apply_permutation(&perm);
    }

    /// Rearranges every array so that new element `k` is old element `perm[k]`.
    /// The gas block must map onto itself (as [`Particles::sort_blocks_by_key`] does).
    pub fn apply_permutation(&mut self, perm: &[usize]) {
        let ng = self.count(Species::Gas);
        debug_assert!(perm[..ng].iter().all(|&i| i < ng));
        self.gas.permute(&perm[..ng]);
        let r = self.range(Species::NewStars);
        debug_assert!(perm[r.clone()].iter().all(|&i| r.contains(&i)));
        let local: Vec<usize> = perm[r.clone()].iter().map(|&i| i - r.start).collect();
        self.stars.permute(&local);
        particle_fields!(self, |f| gather(f, perm));
    }

    /// Centre of mass [kpc].
    pub fn centre_of_mass(&self) -> DVec3 {
        let m = self.total_mass();
        if m == 0.0 {
            return DVec3::ZERO;
        }
        self.pos
            .iter()
            .zip(&self.mass)
            .fold(DVec3::ZERO, |acc, (p, &mi)| acc + *p * mi)
            / m
    }

    /// Moves the centre of mass to the origin and removes its velocity.
    pub fn to_centre_of_mass_frame(&mut self) {
        let m = self.total_mass();
        if m == 0.0 {
            return;
        }
        let com = self.centre_of_mass();
        let vcom = self
            .vel
            .iter()
            .zip(&self.mass)
            .fold(DVec3::ZERO, |acc, (v, &mi)| acc + *v * mi)
            / m;
        for p in &mut self.pos {
            *p -= com;
        }
        for v in &mut self.vel {
            *v -= vcom;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Pushing species out of order still yields contiguous blocks in storage order.
    #[test]
    fn blocks_stay_contiguous() {
        let mut p = Particles::new();
        p.push(Species::Disc, 1, 1.0, DVec3::X, DVec3::ZERO);
        p.push_gas(2, 2.0, DVec3::Y, DVec3::ZERO, 20.0, 0.1);
        p.push_new_star(3, 3.0, DVec3::Z, DVec3::ZERO, 0.5, -0.3);
        p.push_new_star(5, 5.0, DVec3::ONE, DVec3::ZERO, 0.7, -0.1);
        p.push_gas(4, 4.0, DVec3::ONE, DVec3::ZERO, 40.0, 0.1);
        assert_eq!(p.range(Species::Gas), 0..2);
        assert_eq!(p.range(Species::Disc), 2..3);
        assert_eq!(p.range(Species::NewStars), 3..5);
        assert_eq!(p.id, vec![2, 4, 1, 3, 5]);
        assert_eq!(p.species_of(3), Species::NewStars);
        let keys = vec![9, 1, 0, 7, 2];
        p.sort_blocks_by_key(&keys);
        assert_eq!(p.id, vec![4, 2, 1, 5, 3]);
        assert_eq!(p.mass, vec![4.0, 2.0, 1.0, 5.0, 3.0]);
        assert_eq!(p.gas.entropy, vec![40.0, 20.0]);
        assert_eq!(p.stars.birth_time, vec![0.7, 0.5]);
        assert_eq!(p.stars.metallicity, vec![-0.1, -0.3]);
    }

    /// Converting gas moves it, with its mass, to the end of the new-star block
    /// and keeps every other particle's data with it.
    #[test]
    fn converted_gas_becomes_the_last_new_stars() {
        let mut p = Particles::new();
        for k in 0..4 {
            p.push_gas(
                k,
                1.0 + k as f64,
                DVec3::splat(k as f64),
                DVec3::ZERO,
                10.0 * k as f64,
                0.1,
            );
            p.gas.metallicity[k as usize] = -(k as f64);
        }
        p.push(Species::Disc, 10, 7.0, DVec3::X, DVec3::ZERO);
        p.push_new_star(11, 0.5, DVec3::Y, DVec3::ZERO, 0.25, 0.0);
        let m = p.total_mass();
        let perm = p.convert_gas_to_stars(&[1, 3], 2.0);
        assert_eq!(perm, vec![0, 2, 4, 5, 1, 3]);
        assert_eq!(p.id, vec![0, 2, 10, 11, 1, 3]);
        assert_eq!(p.range(Species::Gas), 0..2);
        assert_eq!(p.range(Species::NewStars), 3..6);
        assert_eq!(p.gas.entropy, vec![0.0, 20.0]);
        assert_eq!(p.stars.birth_time, vec![0.25, 2.0, 2.0]);
        assert_eq!(p.stars.metallicity, vec![0.0, -1.0, -3.0]);
        assert_eq!(p.total_mass(), m);
        assert_eq!(p.mass[4], 2.0);
    }
}
