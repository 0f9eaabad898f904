//! `--view` and `--record FILE.rrd`: the running soil in Rerun (its Rust SDK; the Python
//! `rerun-sdk` of the same version reads the recordings).
//!
//! The thread that steps builds a [`Frame`] of plain data every `1 / view_rate_hz` seconds of
//! simulated time and hands it over without waiting ([`Recorder::offer`]: a full queue drops
//! the frame and counts it); a thread of its own turns frames into Rerun entities and writes
//! them. Entities (one timeline `tick`, one `sim_time`):
//! - `world/surface/<wheel>`: the surface the wheel's patch covers, a mesh coloured by sinkage
//!   (blue: none, red: the frame's deepest);
//! - `world/wheel/<wheel>`: the wheel's outline and centre; `…/contacts`: the contact points;
//!   `…/forces`: the force on the soil at each point, the largest half the wheel's radius long;
//! - `section/<wheel>`: energy absorbed per element, J/m³, in the vertical section through the
//!   terrain along the wheel's path (layers × columns; where the terrain is in this process);
//! - `wheels/<wheel>/{Fx_N, Fz_N, sinkage_m, energy_J, power_W}`: time series;
//! - `daemon/{soil_step_ms, patch_ms, deadline_misses, clients, rejected/<reason>}`: health.

#[cfg(not(feature = "view"))]
use anyhow::Result;
use std::path::PathBuf;
use vti_protocol::ContactPoint;

/// The flags `vti run` and `vti serve` share.
#[derive(Debug, Clone, clap::Args)]
pub struct ViewArgs {
    /// Show the run live in a Rerun viewer (spawns `rerun` from PATH, `pip install
    /// rerun-sdk==0.36.3`, or streams to one already listening).
    #[arg(long)]
    pub view: bool,
    /// Write a Rerun recording (`.rrd`; open it with `rerun FILE.rrd`).
    #[arg(long, value_name = "FILE.rrd")]
    pub record: Option<PathBuf>,
    /// Frames per second of simulated time the view shows.
    #[arg(long, default_value_t = 10.0)]
    pub view_rate_hz: f64,
}

/// A patch's surface: heights on a grid and how far each node sank.
#[cfg_attr(not(feature = "view"), allow(dead_code, reason = "the frame is built, and only the viewer reads it"))]
#[derive(Debug, Clone)]
pub struct Surface {
    /// World (x, y) of node (0, 0), m.
    pub origin_m: [f64; 2],
    pub spacing_m: f64,
    pub nx: usize,
    pub ny: usize,
    /// World heights, x fastest, m.
    pub height_m: Vec<f32>,
    /// Undisturbed minus current height, m.
    pub sinkage_m: Vec<f32>,
}

impl Surface {
    /// The surface of an `n = [nx, ny]` grid of nodes from `origin_m` at `spacing_m`: node
    /// `k`'s world height from `height`, and its sinkage below `undisturbed(x, y)` (0 where
    /// the ground has no height).
    pub fn of_grid(
        origin_m: [f64; 2],
        spacing_m: f64,
        n: [usize; 2],
        height: impl Fn(usize) -> f64,
        undisturbed: impl Fn(f64, f64) -> Option<f64>,
    ) -> Surface {
        let [nx, ny] = n;
        let mut height_m = Vec::with_capacity(nx * ny);
        let mut sinkage_m = Vec::with_capacity(nx * ny);
        for j in 0..ny {
            for i in 0..nx {
                let z = height(j * nx + i);
                let (x, y) = (origin_m[0] + i as f64 * spacing_m, origin_m[1] + j as f64 * spacing_m);
                height_m.push(z as f32);
                sinkage_m.push(undisturbed(x, y).map_or(0.0, |z0| (z0 - z) as f32));
            }
        }
        Surface { origin_m, spacing_m, nx, ny, height_m, sinkage_m }
    }
}

/// One wheel in a frame.
#[cfg_attr(not(feature = "view"), allow(dead_code, reason = "the frame is built, and only the viewer reads it"))]
#[derive(Debug, Clone)]
pub struct WheelFrame {
    pub id: u32,
    pub centre_m: [f64; 3],
    /// Unit spin axis, world frame.
    pub axle: [f64; 3],
    pub radius_m: f64,
    /// Force on the tire (spindle), N.
    pub force_n: [f64; 3],
    /// How deep the tire's lowest point is below the undisturbed surface, m, where the tire
    /// model says (`vti run`).
    pub sinkage_m: Option<f64>,
    pub energy_total_j: f64,
    pub power_w: f64,
    pub contacts: Vec<ContactPoint>,
    pub surface: Option<Surface>,
    pub section: Option<vti_terrain::EnergySection>,
}

/// The daemon's health in a frame.
#[cfg_attr(not(feature = "view"), allow(dead_code, reason = "the frame is built, and only the viewer reads it"))]
#[derive(Debug, Clone, Default)]
pub struct Health {
    pub soil_step_ms: Option<f64>,
    pub patch_ms: Option<f64>,
    pub deadline_misses: Option<u64>,
    pub clients: Option<usize>,
    /// Rejected inputs by reason, all reasons (zeros included).
    pub rejected: Vec<(&'static str, u64)>,
}

/// What the view shows at one tick.
#[cfg_attr(not(feature = "view"), allow(dead_code, reason = "the frame is built, and only the viewer reads it"))]
#[derive(Debug, Clone)]
pub struct Frame {
    pub tick: u64,
    pub time_s: f64,
    pub wheels: Vec<WheelFrame>,
    pub health: Health,
}

#[cfg(feature = "view")]
pub use rr::Recorder;

/// Without the `view` feature: `--view` and `--record` say how to get them.
#[cfg(not(feature = "view"))]
#[derive(Debug)]
pub struct Recorder;

#[cfg(not(feature = "view"))]
impl Recorder {
    pub fn start(args: &ViewArgs, _app: &str, _dt_s: f64) -> Result<Option<Recorder>> {
        anyhow::ensure!(
            !args.view && args.record.is_none(),
            "this vti was built without the `view` feature: --view and --record need `cargo build -p vti-cli --features view`"
        );
        Ok(None)
    }

    pub fn due(&self, _tick: u64, _last: bool) -> bool {
        false
    }

    pub fn offer(&mut self, _frame: Frame) {}

    pub fn offer_with(&mut self, _make: impl FnOnce() -> Frame + Send + 'static) {}

    pub fn charge(&mut self, _d: std::time::Duration) {}

    pub fn finish(self) -> Result<(u64, u64, std::time::Duration)> {
        Ok((0, 0, Default::default()))
    }
}

#[cfg(feature = "view")]
mod rr {
    use super::{Frame, ViewArgs};
    use anyhow::{Context, Result};
    use std::sync::mpsc;
    use std::thread::JoinHandle;

    /// The recorder: frames in, a Rerun stream out, on a thread of its own.
    #[derive(Debug)]
    pub struct Recorder {
        tx: Option<mpsc::SyncSender<Job>>,
        thread: Option<JoinHandle<Result<u64>>>,
        every_ticks: u64,
        dropped: u64,
        /// Time the stepping thread spent making and handing over frames.
        charged: std::time::Duration,
    }

    /// Frames the queue holds before the stepping thread drops one.
    const QUEUE: usize = 8;

    /// A frame, or what makes one on the view's thread.
    type Job = Box<dyn FnOnce() -> Frame + Send>;

    impl Recorder {
        /// A recorder for `args`, or `None` when neither `--view` nor `--record` is given. `dt_s`
        /// is the tick.
        pub fn start(args: &ViewArgs, app: &'static str, dt_s: f64) -> Result<Option<Recorder>> {
            if !args.view && args.record.is_none() {
                return Ok(None);
            }
            anyhow::ensure!(
                args.view_rate_hz.is_finite() && args.view_rate_hz > 0.0,
                "--view-rate-hz {} must be > 0",
                args.view_rate_hz
            );
            let every_ticks = ((1.0 / (args.view_rate_hz * dt_s)).round() as u64).max(1);
            let rec = stream(args, app)?;
            let (tx, rx) = mpsc::sync_channel::<Job>(QUEUE);
            let thread = std::thread::Builder::new()
                .name("vti-view".into())
                .spawn(move || -> Result<u64> {
                    let mut frames = 0;
                    for job in rx {
                        log_frame(&rec, &job())?;
                        frames += 1;
                    }
                    rec.flush_blocking().context("writing the Rerun stream")?;
                    Ok(frames)
                })
                .context("starting the view's thread")?;
            Ok(Some(Recorder { tx: Some(tx), thread: Some(thread), every_ticks, dropped: 0, charged: Default::default() }))
        }

        /// Whether tick `tick` (or the last tick, `last`) gets a frame.
        pub fn due(&self, tick: u64, last: bool) -> bool {
            last || tick.is_multiple_of(self.every_ticks)
        }

        /// Hands a frame over without waiting: dropped (and counted) when the queue is full.
        pub fn offer(&mut self, frame: Frame) {
            self.offer_with(move || frame);
        }

        /// Counts time the stepping thread spent on the view (making a frame).
        pub fn charge(&mut self, d: std::time::Duration) {
            self.charged += d;
        }

        /// As [`Recorder::offer`], the frame made by `make` on the view's thread.
        pub fn offer_with(&mut self, make: impl FnOnce() -> Frame + Send + 'static) {
            if let Some(tx) = &self.tx {
                if let Err(mpsc::TrySendError::Full(_) | mpsc::TrySendError::Disconnected(_)) = tx.try_send(Box::new(make)) {
                    self.dropped += 1;
                }
            }
        }

        /// Closes the stream: waits for every queued frame to be written. Returns (frames written,
        /// frames dropped, time the stepping thread spent on the view).
        pub fn finish(mut self) -> Result<(u64, u64, std::time::Duration)> {
            self.tx = None;
            let written = match self.thread.take().map(JoinHandle::join) {
                Some(Ok(r)) => r?,
                Some(Err(_)) => anyhow::bail!("the view's thread panicked"),
                None => 0,
            };
            if self.dropped > 0 {
                tracing::warn!(dropped = self.dropped, "the view could not keep up: frames dropped (lower --view-rate-hz)");
            }
            Ok((written, self.dropped, self.charged))
        }
    }

    impl Drop for Recorder {
        /// Writes what is queued (a daemon stopped by a signal still closes its recording).
        fn drop(&mut self) {
            self.tx = None;
            match self.thread.take().map(JoinHandle::join) {
                Some(Ok(Ok(frames))) => tracing::info!(
                    frames,
                    dropped = self.dropped,
                    tick_thread_ms = self.charged.as_secs_f64() * 1e3,
                    "view closed: the frames written, those dropped, and the tick thread's time on them"
                ),
                Some(Ok(Err(e))) => tracing::error!("the recording: {e:#}"),
                _ => {}
            }
        }
    }

    fn stream(args: &ViewArgs, app: &'static str) -> Result<rerun::RecordingStream> {
        let b = rerun::RecordingStreamBuilder::new(app);
        let rec = match (&args.record, args.view) {
            (Some(path), false) => b.save(path).with_context(|| format!("cannot write the recording {}", path.display()))?,
            (None, _) => {
                b.spawn().context("cannot start or reach a Rerun viewer (is `rerun` on PATH? pip install rerun-sdk==0.36.3)")?
            }
            (Some(path), true) => {
                rerun::spawn(&rerun::SpawnOptions::default())
                    .context("cannot start a Rerun viewer (is `rerun` on PATH? pip install rerun-sdk==0.36.3)")?;
                let url = format!("rerun+http://127.0.0.1:{}/proxy", rerun::DEFAULT_SERVER_PORT);
                let file =
                    rerun::sink::FileSink::new(path).with_context(|| format!("cannot write the recording {}", path.display()))?;
                b.set_sinks((rerun::sink::GrpcSink::new(url.parse().context("viewer url")?), file))?
            }
        };
        rec.log_static("world", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP())?;
        Ok(rec)
    }

    /// Blue (0) to red (1) through cyan, green and yellow.
    fn colour(t: f32) -> rerun::Color {
        const STOPS: [[f32; 3]; 5] =
            [[0.19, 0.07, 0.23], [0.12, 0.57, 0.95], [0.33, 0.93, 0.35], [0.98, 0.73, 0.15], [0.78, 0.09, 0.05]];
        let t = t.clamp(0.0, 1.0) * (STOPS.len() - 1) as f32;
        let k = (t.floor() as usize).min(STOPS.len() - 2);
        let f = t - k as f32;
        let c = |m: usize| ((STOPS[k][m] * (1.0 - f) + STOPS[k + 1][m] * f) * 255.0) as u8;
        rerun::Color::from_rgb(c(0), c(1), c(2))
    }

    fn log_frame(rec: &rerun::RecordingStream, f: &Frame) -> Result<()> {
        rec.set_time_sequence("tick", f.tick as i64);
        rec.set_duration_secs("sim_time", f.time_s);
        for w in &f.wheels {
            let id = w.id;
            if let Some(s) = &w.surface {
                let deepest = s.sinkage_m.iter().copied().fold(0.0f32, f32::max).max(1e-4);
                let pos = (0..s.ny).flat_map(|j| {
                    (0..s.nx).map(move |i| {
                        [
                            (s.origin_m[0] + i as f64 * s.spacing_m) as f32,
                            (s.origin_m[1] + j as f64 * s.spacing_m) as f32,
                            s.height_m[j * s.nx + i],
                        ]
                    })
                });
                let mut tris = Vec::with_capacity(2 * s.nx * s.ny);
                for j in 0..s.ny.saturating_sub(1) {
                    for i in 0..s.nx.saturating_sub(1) {
                        let a = (j * s.nx + i) as u32;
                        let (b, c, d) = (a + 1, a + s.nx as u32, a + s.nx as u32 + 1);
                        tris.push([a, b, d]);
                        tris.push([a, d, c]);
                    }
                }
                rec.log(
                    format!("world/surface/{id}"),
                    &rerun::Mesh3D::new(pos.collect::<Vec<_>>())
                        .with_triangle_indices(tris)
                        .with_vertex_colors(s.sinkage_m.iter().map(|&z| colour(z / deepest))),
                )?;
            }
            // The outline: a circle about the axle through the centre.
            let a = glam::DVec3::from(w.axle).normalize_or(glam::DVec3::Y);
            let u = a.any_orthonormal_vector();
            let v = a.cross(u);
            let c = glam::DVec3::from(w.centre_m);
            let ring: Vec<[f32; 3]> = (0..=48)
                .map(|k| {
                    let t = k as f64 / 48.0 * std::f64::consts::TAU;
                    (c + w.radius_m * (t.cos() * u + t.sin() * v)).as_vec3().to_array()
                })
                .collect();
            rec.log(format!("world/wheel/{id}"), &rerun::LineStrips3D::new([ring]))?;
            rec.log(format!("world/wheel/{id}/centre"), &rerun::Points3D::new([c.as_vec3().to_array()]).with_radii([0.02]))?;
            let at: Vec<[f32; 3]> = w.contacts.iter().map(|p| p.position_m.map(|x| x as f32)).collect();
            rec.log(format!("world/wheel/{id}/contacts"), &rerun::Points3D::new(at.iter().copied()).with_radii([0.004]))?;
            // Longest arrow half the wheel's radius: a wheel's points carry from newtons (a
            // small robot) to 100 kN (the paper's sinking), no fixed scale reads for both.
            let longest = w.contacts.iter().map(|p| glam::Vec3::from(p.force_n).length() as f64).fold(0.0, f64::max);
            let m_per_n = if longest > 0.0 { 0.5 * w.radius_m / longest } else { 0.0 };
            rec.log(
                format!("world/wheel/{id}/forces"),
                &rerun::Arrows3D::from_vectors(w.contacts.iter().map(|p| p.force_n.map(|x| (x as f64 * m_per_n) as f32)))
                    .with_origins(at),
            )?;
            if let Some(s) = &w.section {
                let data = rerun::TensorData::new(
                    vec![s.layers as u64, s.columns as u64],
                    rerun::TensorBuffer::F32(s.energy_j_m3.clone().into()),
                )
                .with_dim_names(["layer", "column"]);
                rec.log(format!("section/{id}"), &rerun::Tensor::new(data))?;
            }
            let peak = w.surface.as_ref().map(|s| s.sinkage_m.iter().copied().fold(0.0f32, f32::max) as f64);
            let series = [
                ("Fx_N", Some(w.force_n[0])),
                ("Fz_N", Some(w.force_n[2])),
                ("sinkage_m", w.sinkage_m),
                ("peak_sinkage_m", peak),
                ("energy_J", Some(w.energy_total_j)),
                ("power_W", Some(w.power_w)),
            ];
            for (name, value) in series {
                if let Some(v) = value {
                    rec.log(format!("wheels/{id}/{name}"), &rerun::Scalars::single(v))?;
                }
            }
        }
        let h = &f.health;
        let health = [
            ("soil_step_ms", h.soil_step_ms),
            ("patch_ms", h.patch_ms),
            ("deadline_misses", h.deadline_misses.map(|x| x as f64)),
            ("clients", h.clients.map(|x| x as f64)),
        ];
        for (name, value) in health {
            if let Some(v) = value {
                rec.log(format!("daemon/{name}"), &rerun::Scalars::single(v))?;
            }
        }
        for (reason, n) in &h.rejected {
            rec.log(format!("daemon/rejected/{reason}"), &rerun::Scalars::single(*n as f64))?;
        }
        Ok(())
    }
}

/// The daemon's frames into a recorder (`vti serve --view/--record`): frames every
/// 1/view_rate_hz of simulated time in lock-step, of wall time in real time; each made into a
/// view frame on the view's thread.
#[derive(Debug)]
pub struct ViewTap {
    recorder: Recorder,
    interval: std::time::Duration,
    last: Option<std::time::Instant>,
    ground: std::sync::Arc<vti_ground::Ground>,
    /// When the frame being made was asked for (its cost is charged on `offer`).
    asked: Option<std::time::Instant>,
}

impl ViewTap {
    pub fn new(recorder: Recorder, view_rate_hz: f64, ground: vti_ground::Ground) -> ViewTap {
        ViewTap {
            recorder,
            interval: std::time::Duration::from_secs_f64(1.0 / view_rate_hz),
            last: None,
            ground: std::sync::Arc::new(ground),
            asked: None,
        }
    }
}

impl vti_server::Tap for ViewTap {
    fn wants(&mut self, tick: u64, real_time: bool, now: std::time::Instant) -> bool {
        let due = if real_time {
            self.last.is_none_or(|t| now.duration_since(t) >= self.interval)
        } else {
            self.recorder.due(tick, false)
        };
        if due {
            self.last = Some(now);
            self.asked = Some(now);
        }
        due
    }

    fn offer(&mut self, f: vti_server::TapFrame) {
        let ground = self.ground.clone();
        self.recorder.offer_with(move || frame_of(f, &ground));
        if let Some(t) = self.asked.take() {
            self.recorder.charge(t.elapsed());
        }
    }
}

/// A view frame of the daemon's frame.
pub fn frame_of(f: vti_server::TapFrame, ground: &vti_ground::Ground) -> Frame {
    let wheels = f
        .wheels
        .into_iter()
        .map(|w| {
            let mut force = [0.0; 3];
            for c in &w.contacts {
                for (a, b) in force.iter_mut().zip(c.force_n) {
                    // The tire feels the opposite of what it puts on the soil.
                    *a -= b;
                }
            }
            let surface = w.patch.as_ref().map(|p| {
                Surface::of_grid(
                    p.origin_m,
                    p.spacing_m,
                    p.size,
                    |n| p.height_datum_m + p.nodes[n].height_m as f64,
                    |x, y| ground.height(x, y),
                )
            });
            WheelFrame {
                id: w.id,
                centre_m: w.state.position_m,
                axle: axle(w.state.orientation_wxyz),
                radius_m: w.state.radius_m,
                force_n: force,
                sinkage_m: None,
                energy_total_j: f.energy_total_j,
                power_w: w.power_w,
                contacts: w
                    .contacts
                    .iter()
                    .map(|c| ContactPoint {
                        position_m: c.position_m,
                        force_n: c.force_n.map(|x| x as f32),
                        ..Default::default()
                    })
                    .collect(),
                surface,
                section: w.section,
            }
        })
        .collect();
    let health = Health {
        soil_step_ms: Some(f.step_ms),
        patch_ms: None,
        deadline_misses: Some(f.stats.deadline_misses),
        clients: Some(f.clients),
        rejected: vti_server::validate::Reject::NAMES.iter().zip(f.stats.rejected).map(|(n, v)| (*n, v)).collect(),
    };
    Frame { tick: f.tick, time_s: f.time_s, wheels, health }
}

/// The spin axis of a wheel whose orientation is `q` (w, x, y, z): the body y axis.
pub fn axle(q: [f64; 4]) -> [f64; 3] {
    let q = glam::DQuat::from_xyzw(q[1], q[2], q[3], q[0]);
    (q * glam::DVec3::Y).to_array()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_axle_of_a_wheel_spinning_about_y_stays_y_and_turns_with_its_heading() {
        let spin = 0.7f64;
        let a = axle([(0.5 * spin).cos(), 0.0, (0.5 * spin).sin(), 0.0]);
        approx::assert_abs_diff_eq!(a[0], 0.0, epsilon = 1e-12);
        approx::assert_abs_diff_eq!(a[1], 1.0, epsilon = 1e-12);
        // Heading 90° about z: the axle points along −x.
        let h = std::f64::consts::FRAC_PI_2;
        let a = axle([(0.5 * h).cos(), 0.0, 0.0, (0.5 * h).sin()]);
        approx::assert_abs_diff_eq!(a[0], -1.0, epsilon = 1e-12);
    }
}
