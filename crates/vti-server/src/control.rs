//! Control requests: register and release wheels, reset the terrain, write a snapshot, report
//! statistics. Who may do what: any client registers free wheels and asks for stats; only a
//! wheel's owner releases it; only a client that owns a wheel, or one named in
//! `admin_clients`, resets the terrain or writes a snapshot, and snapshots go only into
//! `snapshot_dir`, by plain file name.

use crate::backend::make_backend;
use crate::daemon::State;
use crate::sequencer::Refusal;
use crate::services::Ports;
use crate::snapshot::{self, Snapshot};
use crate::validate::Reject;
use iceoryx2::prelude::Service;
use std::time::Instant;
use vti_protocol::*;

impl State {
    /// A Stats page (docs/PROTOCOL.md): the counters of [`crate::stats::Stats::page`] (0–6), the
    /// daemon's mode and rates (7: [mode 0 lock-step / 1 real time, wheels registered, vehicle
    /// Hz, soil Hz], message: the instance), the split (8: [region, regions, halo tiles, 0]; a
    /// whole world is region 0 of 1), or wheel i (100 + i: [registered 1/0, the client's
    /// pid, its newest state tick, its newest contacts tick], −1 for none; message: the client's
    /// name). `None` for a page that does not exist.
    fn stats_page(&self, page: u32) -> Option<([f64; 4], String)> {
        if let Some(values) = self.stats.page(page) {
            let msg =
                format!("deadline misses {}, lock-step timeouts {}", self.stats.deadline_misses, self.stats.lock_step_timeouts);
            return Some((values, msg));
        }
        if page == STATS_PAGE_DAEMON {
            let c = &self.cfg;
            let (mode, vehicle_hz, soil_hz) = match c.mode {
                crate::Mode::LockStep => (0.0, 1.0 / c.dt_s, 1.0 / (c.dt_s * c.soil_every_ticks.max(1) as f64)),
                crate::Mode::RealTime => (1.0, c.tick_rate_hz, c.soil_rate_hz),
            };
            return Some(([mode, self.seq.registered() as f64, vehicle_hz, soil_hz], c.instance.clone()));
        }
        if page == STATS_PAGE_SPLIT {
            return Some(match &self.split {
                Some(o) => {
                    let own = o.regions[o.region];
                    let v = [o.region as f64, o.regions.len() as f64, o.halo_tiles as f64, 0.0];
                    (v, format!("region {} of {}: own {own}, halo {} tile(s)", o.region, o.regions.len(), o.halo_tiles))
                }
                None => ([0.0, 1.0, 0.0, 0.0], "the whole world".into()),
            });
        }
        let i = page.checked_sub(STATS_PAGE_WHEEL).filter(|&i| (i as usize) < self.seq.capacity())?;
        let tick = |t: Option<u64>| t.map_or(-1.0, |t| t as f64);
        Some(match self.seq.wheel(i) {
            Some(w) => ([1.0, w.pid as f64, tick(w.last_state_tick()), tick(w.last_contacts_tick())], w.name.clone()),
            None => ([0.0, 0.0, -1.0, -1.0], String::new()),
        })
    }

    /// Answers one control request; `sender` is the node id from the message header (the
    /// request's own `node_id` only routes the reply).
    pub(crate) fn control<S: Service>(&mut self, p: &Ports<S>, req: &ControlRequest, sender: u128) {
        let name = read_str(&req.client_name);
        let who = format!("client '{name}' (pid {})", req.pid);
        if req.version != PROTOCOL_VERSION {
            self.reject_control(&who, Reject::Version { got: req.version });
            let msg = format!("protocol version {} refused: the daemon speaks {PROTOCOL_VERSION}", req.version);
            return self.reply(p, req, Status::VersionMismatch, req.wheel_id, [PROTOCOL_VERSION as f64, 0.0, 0.0, 0.0], &msg);
        }
        let now = Instant::now();
        match RequestKind::from_u32(req.kind) {
            Some(RequestKind::Register) => {
                let wanted = (req.wheel_id != u32::MAX).then_some(req.wheel_id);
                match self.seq.register(wanted, sender, req.pid, &name, now) {
                    Ok(i) => {
                        tracing::info!("{who} registered wheel {i}, starting at tick {}", self.seq.tick());
                        self.smear.forget(i);
                        let s = self.cfg.terrain.spacing_m;
                        let regions = self.split.as_ref().map_or(1, |o| o.regions.len()) as f64;
                        // Real time (one daemon): contacts are taken at the daemon's next
                        // wake-up, so the client need not wake it for them.
                        let quiet_contacts = f64::from(u8::from(self.cfg.mode == crate::Mode::RealTime && self.split.is_none()));
                        self.reply(p, req, Status::Ok, i, [s, self.seq.tick() as f64, regions, quiet_contacts], "registered");
                        self.try_step_lock_step(p);
                    }
                    Err(r) => {
                        let status = match r {
                            Refusal::Full { .. } => Status::TooManyWheels,
                            Refusal::NoSuchId { .. } => Status::UnknownWheel,
                            _ => Status::WheelTaken,
                        };
                        self.reply(p, req, status, req.wheel_id, [0.0; 4], &refusal_text(req.wheel_id, &r));
                    }
                }
            }
            Some(RequestKind::Release) => match self.seq.release(req.wheel_id, sender) {
                Ok(_) => {
                    tracing::info!("{who} released wheel {}", req.wheel_id);
                    self.reply(p, req, Status::Ok, req.wheel_id, [0.0; 4], "released");
                    self.try_step_lock_step(p);
                }
                Err(r @ Refusal::NotRegistered) => {
                    self.reply(p, req, Status::UnknownWheel, req.wheel_id, [0.0; 4], &refusal_text(req.wheel_id, &r))
                }
                Err(r) => self.reply(p, req, Status::WheelTaken, req.wheel_id, [0.0; 4], &refusal_text(req.wheel_id, &r)),
            },
            Some(kind @ (RequestKind::Reset | RequestKind::Snapshot)) if !self.may_change_terrain(sender, &name) => {
                self.reject_control(&who, Reject::NotOwner { wheel: req.wheel_id });
                let msg = format!("{kind:?} needs a registered wheel or a name in the daemon's admin_clients");
                self.reply(p, req, Status::NotOwner, 0, [0.0; 4], &msg);
            }
            Some(RequestKind::Reset) => match make_backend(&self.cfg) {
                Ok(b) => {
                    self.soil.replace(b);
                    self.rt.surfaces.iter_mut().for_each(|s| *s = None);
                    self.rt.job_ticks = [None; MAX_WHEELS];
                    self.last_report = Default::default();
                    self.seq.reset(now);
                    tracing::info!("{who} reset the terrain");
                    self.reply(p, req, Status::Ok, 0, [0.0; 4], "reset");
                }
                Err(e) => self.reply(p, req, Status::Failed, 0, [0.0; 4], &e.to_string()),
            },
            Some(RequestKind::Snapshot) => self.snapshot(p, req, &who),
            Some(RequestKind::Stats) => match self.stats_page(req.wheel_id) {
                Some((values, msg)) => self.reply(p, req, Status::Ok, req.wheel_id, values, &msg),
                None => {
                    let msg = format!("stats pages are 0 to {STATS_PAGE_SPLIT}, and {STATS_PAGE_WHEEL} + a wheel id");
                    self.reply(p, req, Status::BadRequest, req.wheel_id, [0.0; 4], &msg)
                }
            },
            None => {
                self.reject_control(&who, Reject::Malformed { detail: format!("unknown request kind {}", req.kind) });
                self.reply(p, req, Status::BadRequest, 0, [0.0; 4], "unknown request kind");
            }
        }
    }

    fn may_change_terrain(&self, sender: u128, name: &str) -> bool {
        self.seq.owns_any(sender) || self.cfg.admin_clients.iter().any(|a| a == name)
    }

    fn snapshot<S: Service>(&mut self, p: &Ports<S>, req: &ControlRequest, who: &str) {
        let name = read_str(&req.path);
        let path = match snapshot::path_in(&self.cfg.snapshot_dir, &name) {
            Ok(path) => path,
            Err(e) => {
                self.reject_control(who, Reject::Malformed { detail: e.to_string() });
                return self.reply(p, req, Status::BadRequest, 0, [0.0; 4], &e.to_string());
            }
        };
        let snap = match Snapshot::of_backend(self.soil.backend().as_mut(), &self.cfg.terrain) {
            Ok(s) => s,
            Err(e) => return self.reply(p, req, Status::Failed, 0, [0.0; 4], &e.to_string()),
        };
        match snap.write(&path) {
            Ok(()) => {
                tracing::info!(path = %path.display(), tick = snap.tick, "{who}: snapshot written");
                self.reply(p, req, Status::Ok, 0, [snap.tick as f64, 0.0, 0.0, 0.0], &path.display().to_string())
            }
            Err(e) => self.reply(p, req, Status::Failed, 0, [0.0; 4], &e.to_string()),
        }
    }

    /// Counts and logs a rejected control request (named by the request itself).
    fn reject_control(&mut self, who: &str, r: Reject) {
        self.stats.rejected[r.kind()] += 1;
        tracing::warn!(reason = Reject::NAMES[r.kind()], "rejected request from {who}: {r}");
    }

    fn reply<S: Service>(&self, p: &Ports<S>, req: &ControlRequest, status: Status, wheel: u32, values: [f64; 4], message: &str) {
        let mut r = ControlReply {
            kind: req.kind,
            request_id: req.request_id,
            node_id: req.node_id,
            status: status as u32,
            wheel_id: wheel,
            tick: self.seq.tick(),
            values,
            ..ControlReply::default()
        };
        write_str(&mut r.message, message);
        p.send_reply(r);
    }
}

fn refusal_text(wheel: u32, r: &Refusal) -> String {
    match r {
        Refusal::Full { max } => format!("all {max} wheels taken"),
        Refusal::NoSuchId { max } => format!("wheel ids are 0..{max}"),
        Refusal::Taken { by } => format!("wheel {wheel} is registered by {by}"),
        Refusal::NotRegistered => "wheel is not registered".into(),
        Refusal::NotOwner { by } => format!("wheel belongs to another client ({by})"),
    }
}
