//! What the live adapters send out after a step: global stats and decimated
//! particle clouds, built on the simulation thread from the state (cheap copies),
//! encoded and sent elsewhere.

use crate::core::diagnostics::{Census, Energies};
use crate::core::particles::{Particles, Species};
use crate::core::sim::{Simulation, StepReport};
use crate::core::units::{internal_to_myr, n_h_cm3, temperature_k_h2, MASS_UNIT_MSUN};
use crate::interfaces::messages::{
    Clock, Float64, GalaxyStats, Header, PointCloud2, RosMessage, Time,
};

/// One particle cloud: float32 fields, `names.len()` values per point.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Cloud {
    /// Field names in point order, e.g. x, y, z, mass_msun.
    pub names: Vec<&'static str>,
    /// Values, point after point.
    pub values: Vec<f32>,
    /// The id hash of each point ([`id_hash`]: what decimation keeps the
    /// smallest of), for merging the clouds of several ranks.
    pub keys: Vec<u64>,
}

impl Cloud {
    /// Number of points.
    pub fn len(&self) -> usize {
        self.values.len() / self.names.len().max(1)
    }

    /// True for a cloud without points.
    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }
}

/// Everything published for one step.
#[derive(Clone, Debug, PartialEq)]
pub struct Snapshot {
    /// Step number.
    pub step: u64,
    /// Simulated time [Myr].
    pub t_myr: f64,
    /// Global statistics.
    pub stats: GalaxyStats,
    /// Gas particles (empty without gas).
    pub gas: Cloud,
    /// Stars: disc, bulge and new stars.
    pub stars: Cloud,
    /// Dark-matter particles.
    pub dark_matter: Cloud,
    /// False for a stats-only snapshot (no clouds built: `max_points` 0).
    pub clouds: bool,
}

/// The topics a snapshot is published and recorded on, in the order of
/// [`Snapshot::encode`]: short key, name (absolute, or relative to the topic
/// prefix) and message type.
pub const TOPICS: [(&str, &str, &str); 7] = [
    ("clock", "/clock", Clock::TYPE),
    ("stats", "stats", GalaxyStats::TYPE),
    ("sfr", "sfr", Float64::TYPE),
    ("h2_fraction", "h2_fraction", Float64::TYPE),
    ("gas", "gas", PointCloud2::TYPE),
    ("stars", "stars", PointCloud2::TYPE),
    ("dark_matter", "dark_matter", PointCloud2::TYPE),
];

/// The full name of a topic of [`TOPICS`] under `prefix` (e.g. `/baryon`).
pub fn topic_name(prefix: &str, name: &str) -> String {
    if name.starts_with('/') {
        name.to_string()
    } else {
        format!("{prefix}/{name}")
    }
}

impl Snapshot {
    /// The stamp of this snapshot at the clock scale (simulated Myr per ROS second).
    pub fn stamp(&self, clock_myr_per_second: f64) -> Time {
        Time::from_secs_f64(self.t_myr / clock_myr_per_second)
    }

    /// The CDR bytes of every topic of [`TOPICS`], in that order (the clouds'
    /// empty in a stats-only snapshot).
    pub fn encode(&self, stamp: Time, frame_id: &str) -> [Vec<u8>; 7] {
        let header = Header {
            stamp,
            frame_id: frame_id.to_string(),
        };
        // A stats-only snapshot has no clouds to encode (empty bytes).
        let cloud = |c: &Cloud| {
            if self.clouds {
                PointCloud2::from_f32(header.clone(), &c.names, &c.values).to_cdr()
            } else {
                Vec::new()
            }
        };
        [
            Clock { clock: stamp }.to_cdr(),
            self.stats.to_cdr(),
            Float64 {
                data: self.stats.sfr_msun_per_yr,
            }
            .to_cdr(),
            Float64 {
                data: self.stats.h2_fraction,
            }
            .to_cdr(),
            cloud(&self.gas),
            cloud(&self.stars),
            cloud(&self.dark_matter),
        ]
    }
}

/// Mixes a particle id into 64 well-spread bits (splitmix64), so that decimation
/// picks the same particles in every frame whatever their storage order.
#[inline]
pub fn id_hash(id: u64) -> u64 {
    crate::core::mix::mix64(id.wrapping_add(crate::core::mix::GOLDEN_GAMMA))
}

/// Indices of at most `max` particles among `candidates`: those with the smallest
/// id hashes (all of them when there are few enough), in storage order.
pub fn decimate(p: &Particles, candidates: Vec<usize>, max: usize) -> Vec<usize> {
    if candidates.len() <= max {
        return candidates;
    }
    let mut keyed: Vec<(u64, usize)> = candidates.iter().map(|&i| (id_hash(p.id[i]), i)).collect();
    keyed.select_nth_unstable(max);
    let mut out: Vec<usize> = keyed[..max].iter().map(|&(_, i)| i).collect();
    out.sort_unstable();
    out
}

/// A decimated cloud of the given species: x, y, z and mass, then the named
/// `extra` fields, computed per particle.
fn cloud_with(
    p: &Particles,
    species: &[Species],
    max: usize,
    extra: &[&'static str],
    fields: impl Fn(usize, &mut Vec<f32>),
) -> Cloud {
    let candidates: Vec<usize> = p.indices_of(species).collect();
    let idx = decimate(p, candidates, max);
    let mut values = Vec::with_capacity(idx.len() * (4 + extra.len()));
    let keys = idx.iter().map(|&i| id_hash(p.id[i])).collect();
    for i in idx {
        let x = p.pos[i];
        values.extend_from_slice(&[
            x.x as f32,
            x.y as f32,
            x.z as f32,
            (p.mass[i] * MASS_UNIT_MSUN) as f32,
        ]);
        fields(i, &mut values);
    }
    let mut names = vec!["x", "y", "z", "mass_msun"];
    names.extend_from_slice(extra);
    Cloud {
        names,
        values,
        keys,
    }
}

/// Rank 0's cloud from every rank's (`parts`: each rank's values and keys,
/// in rank order; `names` their fields): the `max` points of smallest id
/// hash among them, in rank order — exactly the points one process keeps,
/// since each rank kept its own smallest and the hashes are distinct (a
/// bijection of the distinct ids).
fn merged(names: &[&'static str], parts: &[(Vec<f32>, Vec<u64>)], max: usize) -> Cloud {
    let width = names.len().max(1);
    let mut all: Vec<(u64, usize, usize)> = parts
        .iter()
        .enumerate()
        .flat_map(|(r, (_, k))| k.iter().enumerate().map(move |(j, &h)| (h, r, j)))
        .collect();
    if all.len() > max {
        all.select_nth_unstable(max);
        all.truncate(max);
    }
    all.sort_unstable_by_key(|&(_, r, j)| (r, j));
    let mut values = Vec::with_capacity(all.len() * width);
    for &(_, r, j) in &all {
        values.extend_from_slice(&parts[r].0[j * width..(j + 1) * width]);
    }
    Cloud {
        names: names.to_vec(),
        values,
        keys: all.iter().map(|&(h, _, _)| h).collect(),
    }
}

fn cloud(p: &Particles, species: &[Species], max: usize) -> Cloud {
    cloud_with(p, species, max, &[], |_, _| {})
}

/// The gas cloud with its thermal fields at the current time of `sim`, as
/// the HDF5 snapshots hold them (entropy, density and h predicted to now):
/// hydrogen density, temperature, smoothing length, H2 fraction.
fn gas_cloud(p: &Particles, sim: &Simulation, max: usize) -> Cloud {
    let (gamma, t) = (sim.gamma(), sim.time());
    let extra = [
        "n_h_cm3",
        "temperature_k",
        "smoothing_length_kpc",
        "h2_fraction",
    ];
    cloud_with(p, &[Species::Gas], max, &extra, |i, v| {
        let (_, a, rho, h) = crate::core::hydro::sph::predicted(p, &sim.timeline, t, i);
        let u = crate::core::hydro::eos::u_from_entropy(gamma, a, rho);
        v.extend_from_slice(&[
            n_h_cm3(rho) as f32,
            temperature_k_h2(u, gamma, p.gas.h2_fraction[i]) as f32,
            h as f32,
            p.gas.h2_fraction[i] as f32,
        ]);
    })
}

/// The star cloud: disc, bulge and new stars, with age [Myr] and [Fe/H] for
/// the stars formed in the run (NaN for the stars of the initial conditions,
/// whose birth is unknown).
fn star_cloud(p: &Particles, t: f64, max: usize) -> Cloud {
    let r = p.range(Species::NewStars);
    let species = [Species::Disc, Species::Bulge, Species::NewStars];
    cloud_with(p, &species, max, &["age_myr", "metallicity_feh"], |i, v| {
        if r.contains(&i) {
            let k = i - r.start;
            v.push(internal_to_myr(t - p.stars.birth_time[k]) as f32);
            v.push(p.stars.metallicity[k] as f32);
        } else {
            v.extend_from_slice(&[f32::NAN, f32::NAN]);
        }
    })
}

impl Snapshot {
    /// What is published after step `report` of `sim`: the global statistics
    /// (`census`; energies NaN where `energies` is `None`), the run-time `parameters`, and
    /// clouds of at most `max_points` points each (none at all for 0: a
    /// stats-only snapshot). Over ranks it is collective: each rank
    /// decimates its particles, rank 0 merges them into the clouds one
    /// process would publish (the other ranks get theirs only).
    pub fn new(
        sim: &Simulation,
        report: &StepReport,
        c: &Census,
        energies: Option<Energies>,
        wall_s: f64,
        parameters: &[(String, f64)],
        max_points: usize,
    ) -> Snapshot {
        let p = &sim.particles;
        let e = energies.map_or([f64::NAN; 4], |e| {
            [e.kinetic, e.potential, e.thermal, e.total()]
        });
        let stats = GalaxyStats {
            t_myr: internal_to_myr(report.time),
            step: report.step,
            n_particles: c.n_particles,
            n_active: report.n_active as u64,
            dt_min_myr: internal_to_myr(report.dt_min),
            gas_mass_msun: c.gas_mass_msun,
            star_mass_msun: c.star_mass_msun,
            new_star_mass_msun: c.new_star_mass_msun,
            sfr_msun_per_yr: c.sfr_msun_per_yr,
            h2_fraction: c.h2_fraction,
            cold_fraction: c.cold_fraction,
            e_kin: e[0],
            e_pot: e[1],
            e_thermal: e[2],
            e_tot: e[3],
            wall_s,
            parameter_names: parameters.iter().map(|(n, _)| n.clone()).collect(),
            parameter_values: parameters.iter().map(|(_, v)| *v).collect(),
        };
        let clouds = max_points > 0;
        let built = |make: &dyn Fn() -> Cloud| if clouds { make() } else { Cloud::default() };
        let mut s = Snapshot {
            step: report.step,
            t_myr: stats.t_myr,
            stats,
            clouds,
            gas: built(&|| {
                if sim.has_thermal_gas() {
                    gas_cloud(p, sim, max_points)
                } else {
                    cloud(p, &[Species::Gas], max_points)
                }
            }),
            stars: built(&|| star_cloud(p, sim.time(), max_points)),
            dark_matter: built(&|| cloud(p, &[Species::DarkMatter], max_points)),
        };
        if let (Some(comm), true) = (sim.comm(), clouds) {
            let mine: Vec<(&[f32], &[u64])> = [&s.gas, &s.stars, &s.dark_matter]
                .iter()
                .map(|c| (&c.values[..], &c.keys[..]))
                .collect();
            if let Some(got) = comm.gather_root(&crate::core::domain::encode(&mine)) {
                let mut got: Vec<Vec<(Vec<f32>, Vec<u64>)>> =
                    got.iter().map(|b| crate::core::domain::decode(b)).collect();
                for (k, c) in [&mut s.gas, &mut s.stars, &mut s.dark_matter]
                    .into_iter()
                    .enumerate()
                {
                    let parts: Vec<(Vec<f32>, Vec<u64>)> =
                        got.iter_mut().map(|r| std::mem::take(&mut r[k])).collect();
                    *c = merged(&c.names, &parts, max_points);
                }
            }
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    /// Decimation keeps exactly `max` particles, the same ids whatever the order.
    #[test]
    fn decimation_is_reproducible() {
        let mut p = Particles::new();
        for i in 0..1000u64 {
            p.push(
                Species::DarkMatter,
                i,
                1.0,
                DVec3::splat(i as f64),
                DVec3::ZERO,
            );
        }
        let a: Vec<u64> = decimate(&p, (0..1000).collect(), 100)
            .iter()
            .map(|&i| p.id[i])
            .collect();
        let perm: Vec<usize> = (0..1000).rev().collect();
        p.apply_permutation(&perm);
        let mut b: Vec<u64> = decimate(&p, (0..1000).collect(), 100)
            .iter()
            .map(|&i| p.id[i])
            .collect();
        let mut a2 = a.clone();
        a2.sort();
        b.sort();
        assert_eq!(a.len(), 100);
        assert_eq!(a2, b);
    }
}
