//! The Rerun recording (`run.rrd`): particles as `Points3D` per species, the
//! global time series as `Scalars`, parameter changes as `TextLog` entries, on a
//! `step` sequence timeline and a `sim_time` duration timeline (1 s = the clock
//! scale, 1 Myr by default), with a blueprint that opens on the 3D view and the
//! plots; a branched run's variants in one recording, each under its own
//! entity subtree, side by side. Logged from the simulation thread, the one
//! that sets the time (Rerun's time is per thread and per recording).

pub use super::Viewer;
use crate::observe::{Frame, Observer};
use crate::snapshot::Cloud;
use std::path::Path;

/// One Rerun recording of a run (`run.rrd`, and a viewer when connected),
/// from which each variant's logger is made: the run (or a branched run's
/// `base`) at the root of the entity tree, each other variant under
/// `/variants/<name>/`; the blueprint is sent again as variants are added.
pub struct RerunRecording {
    rec: rerun::RecordingStream,
    variants: Vec<String>,
    clock_myr_per_second: f64,
}

/// Records the run (or one variant of a branched run) to Rerun, as an observer.
pub struct RerunLogger {
    rec: rerun::RecordingStream,
    /// Entity path prefix: empty for the run itself, `variants/<name>/` for a variant.
    prefix: String,
    clock: super::RecordClock,
    clock_myr_per_second: f64,
}

fn to_io(e: impl std::fmt::Display) -> std::io::Error {
    std::io::Error::other(e.to_string())
}

/// Species entities, their colours (RGBA) and point radii [kpc].
const SPECIES: [(&str, [u8; 4], f32); 3] = [
    ("particles/gas", [90, 170, 255, 200], 0.03),
    ("particles/stars", [255, 225, 150, 200], 0.02),
    ("particles/dark_matter", [170, 120, 210, 90], 0.03),
];

/// The plots a branched run overlays, one line per variant: title and the
/// series' entity below a variant's root.
const COMPARED: [(&str, &str); 4] = [
    ("star formation rate [Msun/yr]", "stats/sfr/sfr_msun_per_yr"),
    ("gas mass [Msun]", "stats/mass/gas_msun"),
    ("H2 fraction", "stats/fraction/h2"),
    ("cold gas fraction", "stats/fraction/cold"),
];

/// The entity prefix of `variant` (`None`: the run itself, at the root).
pub fn entity_prefix(variant: Option<&str>) -> String {
    variant.map_or(String::new(), |v| format!("variants/{v}/"))
}

/// The history a served recording keeps for viewers that connect late [bytes]:
/// the oldest data goes first beyond it (static data never).
pub const SERVE_HISTORY_BYTES: u64 = 512 << 20;

impl RerunRecording {
    /// Creates `path` (and streams to, or serves for, a viewer as `viewer`
    /// says) and sends the blueprint of the run alone.
    pub fn create(
        path: &Path,
        viewer: &Viewer,
        live: &crate::config::LiveConfig,
    ) -> std::io::Result<Self> {
        let builder = rerun::RecordingStreamBuilder::new("baryon");
        let file = || rerun::sink::FileSink::new(path).map_err(to_io);
        let rec = match viewer {
            Viewer::None => builder.save(path),
            Viewer::Connect(url) => {
                let grpc = rerun::sink::GrpcSink::new(url.parse().map_err(to_io)?);
                builder.set_sinks((file()?, grpc))
            }
            Viewer::Serve(addr) => {
                let (ip, port) = serve_address(addr)?;
                let options = rerun::ServerOptions {
                    memory_limit: rerun::MemoryLimit::from_bytes(SERVE_HISTORY_BYTES),
                    ..Default::default()
                };
                let server = rerun::grpc_server::GrpcServerSink::new(&ip, port, options)
                    .map_err(|e| to_io(format!("--rerun-serve {addr}: {e}")))?;
                builder.set_sinks((file()?, server))
            }
        }
        .map_err(to_io)?;
        let r = Self {
            rec,
            variants: Vec::new(),
            clock_myr_per_second: live.clock_myr_per_second,
        };
        r.send_blueprint()?;
        Ok(r)
    }

    /// The logger of the run itself (`variant` `None`) or of one variant
    /// (then the blueprint shows it beside the others); `recording` says
    /// which steps it logs, and with clouds.
    pub fn logger(
        &mut self,
        variant: Option<&str>,
        recording: super::Recording,
    ) -> std::io::Result<RerunLogger> {
        let prefix = entity_prefix(variant);
        if let Some(v) = variant {
            self.variants.push(v.to_string());
            self.send_blueprint()?;
            // Each line of the overlaid plots is named after its variant.
            let mut named = vec![(v, prefix.clone())];
            if self.variants.len() == 1 {
                named.push((crate::config::BASE_VARIANT, entity_prefix(None)));
            }
            for (label, p) in named {
                for (_, series) in COMPARED {
                    self.rec
                        .log_static(
                            format!("{p}{series}"),
                            &rerun::SeriesLines::new().with_names([label]),
                        )
                        .map_err(to_io)?;
                }
            }
        }
        // The galaxy's disc lies in the x-y plane: z up in the 3D views.
        self.rec
            .log_static(
                format!("{prefix}particles"),
                &rerun::ViewCoordinates::RIGHT_HAND_Z_UP(),
            )
            .map_err(to_io)?;
        Ok(RerunLogger {
            rec: self.rec.clone(),
            prefix,
            clock: super::RecordClock::new(recording),
            clock_myr_per_second: self.clock_myr_per_second,
        })
    }

    /// The blueprint: the run alone opens on its 3D view and its plots; a
    /// branched run lays the variants' 3D views side by side (`base` first)
    /// above the plots of SFR, gas mass, H2 and cold fractions with one line
    /// per variant.
    fn send_blueprint(&self) -> std::io::Result<()> {
        use rerun::blueprint::{
            Blueprint, BlueprintActivation, Horizontal, Spatial3DView, TimeSeriesView, Vertical,
        };
        let bp = if self.variants.is_empty() {
            Blueprint::new(Horizontal::new([
                Spatial3DView::new("galaxy")
                    .with_origin("/particles")
                    .into(),
                Vertical::new([
                    TimeSeriesView::new("energy [1e10 Msun (km/s)^2]")
                        .with_origin("/stats/energy")
                        .into(),
                    TimeSeriesView::new("star formation rate [Msun/yr]")
                        .with_origin("/stats/sfr")
                        .into(),
                    TimeSeriesView::new("fractions")
                        .with_origin("/stats/fraction")
                        .into(),
                    TimeSeriesView::new("masses [Msun]")
                        .with_origin("/stats/mass")
                        .into(),
                ])
                .into(),
            ]))
        } else {
            let all: Vec<(String, String)> =
                std::iter::once((crate::config::BASE_VARIANT.to_string(), entity_prefix(None)))
                    .chain(
                        self.variants
                            .iter()
                            .map(|v| (v.clone(), entity_prefix(Some(v)))),
                    )
                    .collect();
            let views = all.iter().map(|(name, prefix)| {
                Spatial3DView::new(name.as_str())
                    .with_origin(format!("/{prefix}particles"))
                    .into()
            });
            let plots = COMPARED.iter().map(|(title, series)| {
                TimeSeriesView::new(*title)
                    .with_origin("/")
                    .with_contents(all.iter().map(|(_, p)| format!("+ /{p}{series}")))
                    .into()
            });
            Blueprint::new(Vertical::new([
                Horizontal::new(views).into(),
                Horizontal::new(plots).into(),
            ]))
        };
        bp.send(
            &self.rec,
            BlueprintActivation {
                make_active: true,
                make_default: true,
            },
        )
        .map_err(to_io)
    }
}

/// `IP:PORT` of a served recording, checked free now (the server binds it in
/// the background, where a taken port would go unnoticed).
fn serve_address(addr: &str) -> std::io::Result<(String, u16)> {
    let bad = |why: String| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!("--rerun-serve {addr}: {why} (expected IP:PORT, e.g. 127.0.0.1:9876)"),
        )
    };
    let sock: std::net::SocketAddr = addr.parse().map_err(|e| bad(format!("{e}")))?;
    std::net::TcpListener::bind(sock).map_err(|e| bad(format!("cannot listen there: {e}")))?;
    Ok((sock.ip().to_string(), sock.port()))
}

impl RerunLogger {
    /// Creates `path` with the one logger of a run (and a viewer as `viewer`
    /// says); `recording` says which steps are logged.
    pub fn create(
        path: &Path,
        viewer: &Viewer,
        recording: super::Recording,
        live: &crate::config::LiveConfig,
    ) -> std::io::Result<Self> {
        RerunRecording::create(path, viewer, live)?.logger(None, recording)
    }

    fn points(
        &self,
        entity: &str,
        cloud: &Cloud,
        color: [u8; 4],
        radius: f32,
    ) -> std::io::Result<()> {
        let k = cloud.names.len();
        let pos: Vec<[f32; 3]> = cloud
            .values
            .chunks_exact(k)
            .map(|c| [c[0], c[1], c[2]])
            .collect();
        let pts = rerun::Points3D::new(pos).with_radii([radius]);
        // Gas is coloured by temperature: log T from 10^2 (blue) to 10^7 K (red).
        let pts = match cloud.names.iter().position(|&n| n == "temperature_k") {
            Some(t) => pts.with_colors(cloud.values.chunks_exact(k).map(|c| {
                let f = ((c[t].max(1.0).log10() - 2.0) / 5.0).clamp(0.0, 1.0);
                rerun::Color::from_unmultiplied_rgba(
                    (255.0 * f) as u8,
                    (80.0 + 100.0 * (1.0 - (2.0 * f - 1.0).abs())) as u8,
                    (255.0 * (1.0 - f)) as u8,
                    color[3],
                )
            })),
            None => pts.with_colors([rerun::Color::from_unmultiplied_rgba(
                color[0], color[1], color[2], color[3],
            )]),
        };
        // Every other field of the cloud (mass, n_H, T, h, H2 fraction, age,
        // [Fe/H]) as a per-point component, shown when a point is selected;
        // logged with the points, in one row.
        let mut fields = rerun::AnyValues::default();
        for (j, name) in cloud.names.iter().enumerate().skip(3) {
            let v = cloud.values.chunks_exact(k).map(|c| c[j] as f64);
            fields = fields.with_component::<rerun::components::Scalar>(*name, v);
        }
        let row: [&dyn rerun::AsComponents; 2] = [&pts, &fields];
        self.rec
            .log(format!("{}{entity}", self.prefix), &row)
            .map_err(to_io)
    }

    /// Logs a text entry (e.g. a parameter change) at the current time.
    pub fn note(&self, text: &str) -> std::io::Result<()> {
        self.rec
            .log(format!("{}events", self.prefix), &rerun::TextLog::new(text))
            .map_err(to_io)
    }
}

impl Observer for RerunLogger {
    fn name(&self) -> &str {
        "run.rrd"
    }

    fn on_frame(&mut self, frame: &Frame) -> std::io::Result<()> {
        let Some(budget) = self.clock.budget(frame.report.step, frame.report.time) else {
            return Ok(());
        };
        let s = frame.snapshot(budget);
        self.rec.set_time_sequence("step", s.step as i64);
        self.rec
            .set_duration_secs("sim_time", s.t_myr / self.clock_myr_per_second);
        for ((entity, color, radius), cloud) in
            SPECIES.iter().zip([&s.gas, &s.stars, &s.dark_matter])
        {
            if !cloud.is_empty() {
                self.points(entity, cloud, *color, *radius)?;
            }
        }
        let st = &s.stats;
        let mut series = vec![
            ("stats/sfr/sfr_msun_per_yr", st.sfr_msun_per_yr),
            ("stats/fraction/h2", st.h2_fraction),
            ("stats/fraction/cold", st.cold_fraction),
            ("stats/mass/gas_msun", st.gas_mass_msun),
            ("stats/mass/new_stars_msun", st.new_star_mass_msun),
        ];
        if frame.energies.is_some() {
            series.extend([
                ("stats/energy/kinetic", st.e_kin),
                ("stats/energy/potential", st.e_pot),
                ("stats/energy/thermal", st.e_thermal),
                ("stats/energy/total", st.e_tot),
            ]);
        }
        for (entity, v) in series {
            self.rec
                .log(
                    format!("{}{entity}", self.prefix),
                    &rerun::Scalars::single(v),
                )
                .map_err(to_io)?;
        }
        Ok(())
    }

    fn on_parameter(&mut self, c: &crate::params::Change) -> std::io::Result<()> {
        self.note(&format!("parameter {} = {}", c.name, c.value))
    }

    fn finish(&mut self) -> std::io::Result<()> {
        self.rec.flush_blocking().map_err(to_io)
    }

    fn shared(&self) -> bool {
        true
    }
}
