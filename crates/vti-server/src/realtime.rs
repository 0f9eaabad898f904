//! Real time in the daemon: where the soil steps ([`Soil`]), the surfaces patches are cut from
//! ([`RealTime`]), and the tick thread's side of the soil worker ([`crate::soil`]): answering a
//! wheel state from its surface at once, handing the worker each soil period's load, and
//! taking its results (energy, the new surfaces, the states that waited for them).

use crate::clock::DeadlineClock;
use crate::daemon::State;
use crate::sequencer::Weight;
use crate::services::Ports;
use crate::soil::{contacts_tick, covers, Job, SoilWorker, Surface, SurfaceWheel};
use crate::validate::Reject;
use crate::wire::{energy_message, load_shares, wire_header, wire_node};
use iceoryx2::prelude::*;
use std::time::{Duration, Instant};
use vti_protocol::*;
use vti_terrain::{ContactForce, SoilBackend, StepReport};

/// Where the soil steps: on the tick thread (lock-step), or on the soil worker (real time).
pub(crate) enum Soil {
    Inline(Box<dyn SoilBackend>),
    Worker(Box<SoilWorker>),
}

impl Soil {
    /// The backend on this thread (a real-time worker lends it after its job in flight; it
    /// goes back at the end of the wake-up: [`Soil::settle`]).
    pub fn backend(&mut self) -> &mut Box<dyn SoilBackend> {
        match self {
            Soil::Inline(b) => b,
            Soil::Worker(w) => w.backend(),
        }
    }

    /// Puts `backend` in place of the current one (a Reset); in real time the worker drops the
    /// result of its last job on the old soil (and lowers the new backend's threads after its
    /// first step, as it did the first's).
    pub fn replace(&mut self, backend: Box<dyn SoilBackend>) {
        *self.backend() = backend;
        if let Soil::Worker(w) = self {
            w.replaced();
        }
    }

    /// Returns a lent backend to the worker.
    pub fn settle(&mut self) {
        if let Soil::Worker(w) = self {
            w.give_back();
        }
    }
}

/// Real time: the surfaces patches are cut from, and what the next soil step needs.
#[derive(Default)]
pub(crate) struct RealTime {
    /// Each wheel's surface from the newest soil step (installed together).
    pub(crate) surfaces: Vec<Option<Surface>>,
    /// Each wheel's newest state (its next surface is cut ahead of it).
    latest: Vec<Option<WheelState>>,
    /// States no surface covered yet: answered when the next one comes.
    waiting: Vec<Option<WheelState>>,
    /// The job's buffers, back from the worker.
    contacts: Vec<ContactForce>,
    wheels: Vec<SurfaceWheel>,
    spent: Vec<vti_terrain::Patch>,
    /// The step in flight: each wheel's load and newest contacts tick (energy messages).
    job_loads: [f64; MAX_WHEELS],
    pub(crate) job_ticks: [Option<u64>; MAX_WHEELS],
    last_handoff: Option<Instant>,
    /// How long the worker's last soil step took, s (how far ahead surfaces must reach).
    last_job_s: f64,
    /// The next step starts as soon as the worker's job ends ([`State::poll_worker`]), not at
    /// the next period: a soil period found the last step still running, or it cut the first
    /// surfaces of waiting states before the step ([`RealTime::cut_first`]).
    overdue: bool,
    /// This period's step waits for a cut of the surfaces states wait for (once a period, so
    /// a wheel no surface covers does not hold the soil back).
    cut_first: bool,
}

impl RealTime {
    /// Nothing installed yet; in real time the contact buffer sized for every wheel's largest
    /// message (lock-step uses none of it).
    pub fn new(real_time: bool) -> RealTime {
        RealTime {
            surfaces: (0..MAX_WHEELS).map(|_| None).collect(),
            latest: vec![None; MAX_WHEELS],
            waiting: vec![None; MAX_WHEELS],
            contacts: Vec::with_capacity(if real_time { MAX_WHEELS * MAX_CONTACTS } else { 0 }),
            ..Default::default()
        }
    }
}

impl State {
    /// Real time: the patch cut from the wheel's surface at once, or, when the surface does not
    /// cover it (a new wheel, one that jumped), the state waits for the next surface.
    pub(crate) fn publish_from_surface<S: Service>(&mut self, p: &Ports<S>, s: &WheelState, owner: u128) {
        let w = s.wheel_id as usize;
        self.rt.latest[w] = Some(*s);
        let Soil::Worker(worker) = &self.soil else { return };
        let (i0, i1, j0, j1) = match worker.request(s) {
            Ok(range) => range,
            Err(e) => return self.reject(p, s.wheel_id, owner, Reject::Malformed { detail: format!("patch: {e}") }),
        };
        let Some(surface) = self.rt.surfaces[w].as_ref().filter(|f| covers(f.columns, (i0, i1, j0, j1))) else {
            if self.rt.waiting[w].replace(*s).is_none() {
                self.stats.patches_waited += 1;
            }
            return;
        };
        let Some(publisher) = p.patch_pubs.get(w) else { return };
        let (nx, ny) = (i1 - i0 + 1, j1 - j0 + 1);
        let src = &surface.patch;
        let (di, dj, snx) = (i0 - surface.columns.0, j0 - surface.columns.2, src.size[0]);
        match publisher.loan_slice_uninit(nx * ny) {
            Ok(mut sample) => {
                let sp = src.spacing_m;
                *sample.user_header_mut() = PatchHeader {
                    origin_m: [src.origin_m[0] + di as f64 * sp, src.origin_m[1] + dj as f64 * sp],
                    nx: nx as u32,
                    ny: ny as u32,
                    ..wire_header(s.wheel_id, s.tick, surface.contacts_tick, src)
                };
                let sample = sample.write_from_fn(|k| wire_node(&src.nodes[(dj + k / nx) * snx + di + k % nx]));
                match sample.send() {
                    Ok(_) => self.stats.patches_sent += 1,
                    Err(e) => tracing::error!("patch send: {e:?}"),
                }
                p.wake_wheel(s.wheel_id);
            }
            Err(e) => tracing::error!("patch loan: {e:?}"),
        }
    }

    /// Real time, the soil period's wake-up: the step handed over ([`State::soil_tick`]), and
    /// the periods missed counted and logged. A period that found the last step still running
    /// is a missed one: the next step starts when that one ends (no patch waits for either).
    pub(crate) fn soil_period<S: Service>(&mut self, p: &Ports<S>, clock: &mut DeadlineClock) {
        let mut missed = clock.fired(Instant::now());
        if !self.soil_tick(p) {
            missed += 1;
        }
        self.stats.deadline_misses += missed;
        if let Some(n) = clock.note(missed, Instant::now()) {
            tracing::warn!(
                missed = n,
                total = self.stats.deadline_misses,
                "real time: soil periods missed (the soil step takes longer than 1/soil_rate_hz)"
            );
        }
    }

    /// Real time, at each soil period: hands the worker the time-averaged contacts since the
    /// last step and the wheels to cut surfaces for. False when the last step still runs (the
    /// contacts wait for it to end: [`State::poll_worker`] starts the next step then).
    pub(crate) fn soil_tick<S: Service>(&mut self, p: &Ports<S>) -> bool {
        if self.poll_worker(p) {
            // The late step just ended and the poll started the next: this period's.
            return true;
        }
        self.hand_off()
    }

    /// [`State::soil_tick`] once the worker is polled. When states wait for a surface (a new
    /// wheel's first, one that jumped), the worker first cuts theirs from the soil as it is,
    /// and the step follows as soon as that is done: the step may take long (one that takes a
    /// new wheel in builds the transforms of its regions' sizes, tens of ms), and the state
    /// would wait for it.
    fn hand_off(&mut self) -> bool {
        let Soil::Worker(worker) = &self.soil else { return true };
        if worker.busy() {
            self.rt.overdue = true;
            return false;
        }
        if !self.rt.cut_first && self.rt.waiting.iter().any(Option::is_some) {
            self.rt.cut_first = true;
            self.rt.overdue = true;
            self.rt.job_ticks = [None; MAX_WHEELS];
            let job = self.job(None);
            if let Soil::Worker(worker) = &mut self.soil {
                worker.submit(job);
            }
            return true;
        }
        self.rt.cut_first = false;
        self.rt.overdue = false;
        let now = Instant::now();
        let period = 1.0 / self.cfg.soil_rate_hz;
        // The soil step spans the time since the last: its load is the mean over that time.
        // Capped, so a stall (a checkpoint) does not make one huge step.
        let dt = self.rt.last_handoff.map_or(period, |t| now.duration_since(t).as_secs_f64()).clamp(0.25 * period, 4.0 * period);
        self.rt.last_handoff = Some(now);
        for i in 0..MAX_WHEELS as u32 {
            self.rt.job_ticks[i as usize] = self.seq.had_contacts(i).then(|| self.seq.newest_tick(i)).flatten();
        }
        let mut contacts = std::mem::take(&mut self.rt.contacts);
        self.seq.take_loads(Weight::PerWheel, &mut contacts, &mut self.rt.job_loads);
        let job = self.job(Some((contacts, dt)));
        if let Soil::Worker(worker) = &mut self.soil {
            worker.submit(job);
        }
        true
    }

    /// A job for the worker: every registered wheel with a state gets a surface.
    fn job(&mut self, step: Option<(Vec<ContactForce>, f64)>) -> Job {
        let mut wheels = std::mem::take(&mut self.rt.wheels);
        wheels.clear();
        for (i, _) in self.seq.wheels() {
            if let Some(state) = self.rt.latest[i as usize] {
                let newest = self.rt.job_ticks[i as usize].or(self.seq.stepped_tick(i));
                wheels.push(SurfaceWheel { wheel: i, state, contacts_tick: contacts_tick(newest) });
            }
        }
        // A surface must last until the next is installed: a soil period and two steps.
        let lead_s = (2.0 / self.cfg.soil_rate_hz + 2.0 * self.rt.last_job_s).min(0.25);
        Job { step, wheels, spent: std::mem::take(&mut self.rt.spent), lead_s }
    }

    /// Real time: takes the worker's finished job (energy messages, the new surfaces, the
    /// states that waited for them); starts the next step when a soil period passed during
    /// that one (then true), or else a cut-only job when states wait and it is idle.
    pub(crate) fn poll_worker<S: Service>(&mut self, p: &Ports<S>) -> bool {
        let Soil::Worker(worker) = &mut self.soil else { return false };
        if self.soil_failed.is_none() {
            if let Some(why) = worker.failure() {
                tracing::error!("{why}; the daemon stops (restart it with --resume latest)");
                self.soil_failed = Some(why);
                return false;
            }
        }
        if let Some(done) = worker.try_done() {
            self.rt.wheels = done.wheels;
            if let Some((result, contacts)) = done.step {
                self.rt.last_job_s = done.elapsed.as_secs_f64();
                self.rt.contacts = contacts;
                self.finish_soil_step(p, result, done.elapsed);
            }
            for s in done.surfaces {
                let w = s.wheel as usize;
                if let Some(old) = self.rt.surfaces[w].replace(s) {
                    self.rt.spent.push(old.patch);
                }
            }
            for (w, e) in done.failed {
                self.stats.failed_patches += 1;
                tracing::error!(wheel = w, "no surface: {e}");
                if let Some(s) = self.rt.waiting[w as usize].take() {
                    self.notice(p, w, &format!("no patch for tick {}: {e}", s.tick));
                }
            }
            for w in 0..MAX_WHEELS {
                if let Some(s) = self.rt.waiting[w].take() {
                    if let Some(owner) = self.seq.wheel(w as u32).map(|x| x.owner) {
                        self.publish_from_surface(p, &s, owner);
                    }
                }
            }
            // After the waiting patches: a frame never delays one.
            self.tap_frame(None);
            if self.rt.overdue {
                // A period passed during that step (or that job cut the surfaces states waited
                // for before this period's step): the next starts now, over the time since the
                // last (a soil slower than its rate steps back to back, not every other period).
                return self.hand_off();
            }
        }
        let idle = matches!(&self.soil, Soil::Worker(w) if !w.busy());
        if idle && self.rt.waiting.iter().any(Option::is_some) {
            self.rt.job_ticks = [None; MAX_WHEELS];
            let job = self.job(None);
            if let Soil::Worker(worker) = &mut self.soil {
                worker.submit(job);
            }
        }
        false
    }

    /// Real time: a soil step's energy (per step: each wheel that loaded it, then the total).
    fn finish_soil_step<S: Service>(&mut self, p: &Ports<S>, result: Result<StepReport, vti_terrain::StepError>, took: Duration) {
        match result {
            Ok(report) => {
                self.stats.ticks += 1;
                self.stats.soil_steps += 1;
                self.stats.record(took.as_secs_f64() * 1e3);
                self.seq.resume_at(report.tick);
                let shares = load_shares(&self.rt.job_loads);
                self.tap.step(took.as_secs_f64() * 1e3, &shares, report.power_w);
                let wheels = (0..MAX_WHEELS).filter_map(|i| self.rt.job_ticks[i].map(|t| (i as u32, t, shares[i])));
                for (i, tick, share) in wheels.chain([(TOTAL_WHEEL_ID, report.tick, 1.0)]) {
                    match p.energy_pub.send_copy(energy_message(i, tick, &report, share)) {
                        Ok(_) => self.stats.energy_sent += 1,
                        Err(err) => tracing::error!("energy send: {err:?}"),
                    }
                }
                self.last_report = report;
                p.wake_clients();
            }
            Err(e) => {
                self.stats.failed_steps += 1;
                tracing::error!("soil step failed, the soil is unchanged: {e}");
                for i in 0..MAX_WHEELS as u32 {
                    if self.rt.job_ticks[i as usize].is_some() {
                        self.notice(p, i, &format!("a soil step failed, the soil is unchanged: {e}"));
                    }
                }
            }
        }
    }
}
