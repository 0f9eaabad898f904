//! The wheel table and the lock-step sequencer: who owns which wheel, which contacts wait for
//! which tick, when a tick is complete, which wheel state is answered now and which when the
//! daemon gets to its tick, and which wheels a tick has waited for too long. Pure: no ports,
//! no clock of its own (every call that needs the time takes `now`), so every rule has a unit
//! test that needs no shared memory.

use crate::config::Mode;
use crate::validate::Reject;
use std::time::{Duration, Instant};
use vti_protocol::{ContactHeader, WheelState, MAX_CONTACTS, MAX_WHEELS};
use vti_terrain::ContactForce;

/// One registered wheel.
#[derive(Debug)]
pub struct Wheel {
    /// iceoryx2 node id of the client that registered it (from the message header).
    pub owner: u128,
    /// Process id and name the client gave (for logs).
    pub pid: u32,
    pub name: String,
    /// When it was registered.
    pub registered_at: Instant,
    /// Tick of the newest contacts received, if any.
    pending: Option<u64>,
    /// The contacts of every message since the last soil step, in arrival order.
    contacts: Vec<ContactForce>,
    /// How many messages `contacts` holds.
    messages: u32,
    /// Σ|F_z| of those messages (energy attribution).
    load_n: f64,
    /// The newest tick whose contacts the last soil step took.
    stepped: Option<u64>,
    last_state_tick: Option<u64>,
    /// Lock-step: a state for the tick after the daemon's; answered when the daemon gets there.
    deferred: Option<WheelState>,
}

impl Wheel {
    /// The tick of the newest wheel state accepted, if any.
    pub fn last_state_tick(&self) -> Option<u64> {
        self.last_state_tick
    }

    /// The tick of the newest contacts received (waiting for the soil, or stepped), if any.
    pub fn last_contacts_tick(&self) -> Option<u64> {
        self.pending.max(self.stepped)
    }
}

/// Why a register or release request was refused.
#[derive(Debug, Clone, PartialEq)]
pub enum Refusal {
    /// Every wheel id is taken.
    Full { max: usize },
    /// The id asked for is beyond the table.
    NoSuchId { max: usize },
    /// The id asked for is registered (by the client `by`).
    Taken { by: String },
    /// Release of a wheel nobody registered.
    NotRegistered,
    /// Release of another client's wheel.
    NotOwner { by: String },
}

/// What to do with an accepted wheel state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StateAction {
    /// Answer with a patch now.
    Answer,
    /// Lock-step: the state is for the next tick; it is kept and answered when the daemon
    /// gets there ([`Sequencer::take_due`]).
    Deferred,
}

/// How [`Sequencer::take_loads`] weighs the messages it combines.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Weight {
    /// Lock-step: the soil step spans this many vehicle ticks; each message is one of them.
    Ticks(u32),
    /// Real time: each wheel's messages are averaged (a wheel holds its load between its
    /// messages, however many of them fell in the interval).
    PerWheel,
}

/// The wheels and the tick.
#[derive(Debug)]
pub struct Sequencer {
    slots: Vec<Option<Wheel>>,
    mode: Mode,
    /// Lock-step: the tick to step next. Real-time: ticks stepped.
    tick: u64,
    /// Lock-step has begun (enough wheels were registered once).
    started: bool,
    min_wheels: usize,
    /// Lock-step: since when the daemon has waited for the current tick.
    waiting_since: Option<Instant>,
}

impl Sequencer {
    /// An empty table of `max_wheels` ids. Lock-step starts once `min_wheels` are registered.
    pub fn new(max_wheels: usize, mode: Mode, min_wheels: usize) -> Sequencer {
        debug_assert!(max_wheels <= MAX_WHEELS);
        Sequencer {
            slots: (0..max_wheels).map(|_| None).collect(),
            mode,
            tick: 0,
            started: false,
            min_wheels: min_wheels.max(1),
            waiting_since: None,
        }
    }

    /// Continues at `tick` (a resumed terrain that has stepped that many ticks).
    pub fn resume_at(&mut self, tick: u64) {
        self.tick = tick;
    }

    /// Lock-step: the tick to step next. Real-time: ticks stepped.
    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// Wheels registered now.
    pub fn registered(&self) -> usize {
        self.slots.iter().flatten().count()
    }

    /// Size of the wheel table.
    pub fn capacity(&self) -> usize {
        self.slots.len()
    }

    /// The wheel with id `i`, if registered.
    pub fn wheel(&self, i: u32) -> Option<&Wheel> {
        self.slots.get(i as usize).and_then(|w| w.as_ref())
    }

    /// Registered wheels with their ids.
    pub fn wheels(&self) -> impl Iterator<Item = (u32, &Wheel)> {
        self.slots.iter().enumerate().filter_map(|(i, w)| w.as_ref().map(|w| (i as u32, w)))
    }

    /// Whether `node` owns at least one wheel.
    pub fn owns_any(&self, node: u128) -> bool {
        self.wheels().any(|(_, w)| w.owner == node)
    }

    /// "client 'name' (pid p) wheel i", or "wheel i" when it is not registered (for logs).
    pub fn label(&self, i: u32) -> String {
        match self.wheel(i) {
            Some(w) => format!("client '{}' (pid {}) wheel {i}", w.name, w.pid),
            None => format!("wheel {i}"),
        }
    }

    /// Registers wheel `wanted` (or the first free id) for `owner`; returns its id. The wheel
    /// starts at [`Sequencer::tick`].
    pub fn register(&mut self, wanted: Option<u32>, owner: u128, pid: u32, name: &str, now: Instant) -> Result<u32, Refusal> {
        let max = self.slots.len();
        let i = match wanted {
            None => self.slots.iter().position(|w| w.is_none()).ok_or(Refusal::Full { max })?,
            Some(i) if i as usize >= max => return Err(Refusal::NoSuchId { max }),
            Some(i) => i as usize,
        };
        if self.slots[i].is_some() {
            return Err(Refusal::Taken { by: self.label(i as u32) });
        }
        self.slots[i] = Some(Wheel {
            owner,
            pid,
            name: name.to_string(),
            registered_at: now,
            pending: None,
            contacts: Vec::with_capacity(MAX_CONTACTS.min(1024)),
            messages: 0,
            load_n: 0.0,
            stepped: None,
            last_state_tick: None,
            deferred: None,
        });
        self.begin_waiting(now);
        Ok(i as u32)
    }

    /// Releases wheel `i` at its owner's request.
    pub fn release(&mut self, i: u32, owner: u128) -> Result<Wheel, Refusal> {
        match self.wheel(i) {
            None => Err(Refusal::NotRegistered),
            Some(w) if w.owner != owner => Err(Refusal::NotOwner { by: self.label(i) }),
            Some(_) => Ok(self.remove(i)),
        }
    }

    /// Releases every wheel whose owner `gone` says has left; returns them with their ids.
    pub fn release_where(&mut self, mut gone: impl FnMut(&Wheel) -> bool) -> Vec<(u32, Wheel)> {
        let ids: Vec<u32> = self.wheels().filter(|(_, w)| gone(w)).map(|(i, _)| i).collect();
        ids.into_iter().map(|i| (i, self.remove(i))).collect()
    }

    #[allow(clippy::expect_used, reason = "the wheel was checked registered (and owned) before, in this same call chain")]
    fn remove(&mut self, i: u32) -> Wheel {
        let w = self.slots[i as usize].take().expect("checked by the caller");
        if self.registered() == 0 {
            self.waiting_since = None;
        }
        w
    }

    /// Checks who sent a message for `wheel`: it must be registered and owned by `sender`.
    fn owned(&self, wheel: u32, sender: u128) -> Result<&Wheel, Reject> {
        let w = self.wheel(wheel).ok_or(Reject::UnknownWheel { wheel })?;
        if w.owner != sender {
            return Err(Reject::NotOwner { wheel });
        }
        Ok(w)
    }

    /// The tick rules for a wheel state from `sender` (its numbers are checked by
    /// [`crate::validate::check_wheel_state`]): the owner only, never older than the wheel's
    /// last state, and in lock-step at most one tick ahead of the daemon (kept for then).
    #[allow(clippy::expect_used, reason = "the wheel was checked registered (and owned) before, in this same call chain")]
    pub fn accept_state(&mut self, s: &WheelState, sender: u128) -> Result<StateAction, Reject> {
        let w = self.owned(s.wheel_id, sender)?;
        if let Some(last) = w.last_state_tick.filter(|last| s.tick < *last) {
            return Err(Reject::Stale { tick: s.tick, expected: last });
        }
        let ahead = self.mode == Mode::LockStep && s.tick > self.tick;
        if ahead && s.tick > self.tick + 1 {
            return Err(Reject::OutOfOrder { tick: s.tick, expected: self.tick });
        }
        let w = self.slots[s.wheel_id as usize].as_mut().expect("owned");
        w.last_state_tick = Some(s.tick);
        if ahead {
            w.deferred = Some(*s);
            return Ok(StateAction::Deferred);
        }
        Ok(StateAction::Answer)
    }

    /// The tick rules for a contact message from `sender` (its points are checked by
    /// [`crate::validate::check_contacts`]): the owner only, once per tick; in lock-step
    /// exactly the daemon's tick; in real time newer than the wheel's last.
    pub fn accept_contacts(&self, h: &ContactHeader, sender: u128) -> Result<(), Reject> {
        let w = self.owned(h.wheel_id, sender)?;
        match self.mode {
            Mode::LockStep if h.tick < self.tick => Err(Reject::Stale { tick: h.tick, expected: self.tick }),
            Mode::LockStep if h.tick > self.tick => Err(Reject::OutOfOrder { tick: h.tick, expected: self.tick }),
            Mode::LockStep if w.pending == Some(h.tick) => Err(Reject::Duplicate { tick: h.tick }),
            Mode::RealTime => match w.pending {
                Some(t) if h.tick < t => Err(Reject::Stale { tick: h.tick, expected: t }),
                Some(t) if h.tick == t => Err(Reject::Duplicate { tick: h.tick }),
                _ => Ok(()),
            },
            Mode::LockStep => Ok(()),
        }
    }

    /// Keeps accepted contacts of `wheel` for `tick`, beside those of the other ticks since the
    /// last soil step ([`Sequencer::take_loads`] combines them).
    #[allow(clippy::expect_used, reason = "the wheel was checked registered (and owned) before, in this same call chain")]
    pub fn store_contacts(&mut self, wheel: u32, tick: u64, contacts: &[ContactForce]) {
        let w = self.slots[wheel as usize].as_mut().expect("accepted contacts name a registered wheel");
        w.contacts.extend_from_slice(contacts);
        w.messages += 1;
        w.load_n += contacts.iter().map(|c| c.force_n[2].abs()).sum::<f64>();
        w.pending = Some(tick);
    }

    fn begin_waiting(&mut self, now: Instant) {
        if self.mode == Mode::LockStep && self.waiting_since.is_none() && self.started_or_ready() {
            self.started = true;
            self.waiting_since = Some(now);
        }
    }

    fn started_or_ready(&self) -> bool {
        let n = self.registered();
        n > 0 && (self.started || n >= self.min_wheels)
    }

    /// Lock-step: whether the current tick is complete (every registered wheel has sent its
    /// contacts for it, and lock-step has begun). Starts the wait for the tick at `now` if it
    /// had not begun. Never in real time, where the clock steps.
    pub fn ready(&mut self, now: Instant) -> bool {
        if self.mode != Mode::LockStep || !self.started_or_ready() {
            self.waiting_since = None;
            return false;
        }
        self.begin_waiting(now);
        self.wheels().all(|(_, w)| w.pending == Some(self.tick))
    }

    /// Lock-step: the wheels the current tick still waits for, once it has waited `timeout`
    /// or longer at `now`; `None` before that (or when no tick is being waited for).
    pub fn overdue(&self, now: Instant, timeout: Duration) -> Option<(Duration, Vec<u32>)> {
        let since = self.waiting_since?;
        let waited = now.saturating_duration_since(since);
        if waited < timeout {
            return None;
        }
        let missing: Vec<u32> = self.wheels().filter(|(_, w)| w.pending != Some(self.tick)).map(|(i, _)| i).collect();
        (!missing.is_empty()).then_some((waited, missing))
    }

    /// The load of one soil step from the contacts of the vehicle ticks since the last one,
    /// into `out` in wheel-id order (each wheel's messages in arrival order), with each wheel's
    /// load (its mean Σ|F_z|) in `loads_n` (zero for the others); those contacts are consumed.
    /// The forces are time averages ([`Weight`]): the soil step of the combined load over the
    /// whole interval delivers the impulse the vehicle ticks did. A single message is taken as
    /// it is (bit for bit).
    pub fn take_loads(&mut self, weight: Weight, out: &mut Vec<ContactForce>, loads_n: &mut [f64; MAX_WHEELS]) {
        out.clear();
        loads_n.fill(0.0);
        for (i, w) in self.slots.iter_mut().enumerate() {
            let Some(w) = w.as_mut().filter(|w| w.messages > 0) else { continue };
            let scale = match weight {
                Weight::Ticks(n) => 1.0 / n.max(1) as f64,
                Weight::PerWheel => 1.0 / w.messages as f64,
            };
            if scale == 1.0 {
                out.extend_from_slice(&w.contacts);
            } else {
                out.extend(w.contacts.iter().map(|c| ContactForce { force_n: c.force_n.map(|f| f * scale), ..*c }));
            }
            loads_n[i] = w.load_n * scale;
            w.contacts.clear();
            w.messages = 0;
            w.load_n = 0.0;
            w.stepped = w.pending;
        }
    }

    /// Whether wheel `i` sent contacts for the current tick (lock-step), or since the last soil
    /// step (real time): it gets an energy message.
    pub fn had_contacts(&self, i: u32) -> bool {
        self.wheel(i).is_some_and(|w| match self.mode {
            Mode::LockStep => w.pending == Some(self.tick),
            Mode::RealTime => w.messages > 0,
        })
    }

    /// The newest tick of wheel `i` whose contacts the last soil step took.
    pub fn stepped_tick(&self, i: u32) -> Option<u64> {
        self.wheel(i).and_then(|w| w.stepped)
    }

    /// The newest tick of wheel `i` whose contacts have arrived.
    pub fn newest_tick(&self, i: u32) -> Option<u64> {
        self.wheel(i).and_then(|w| w.pending)
    }

    /// The vehicle tick was resolved at `now` (its contacts wait for the next soil step): the
    /// daemon moves to the next tick.
    pub fn finish_tick(&mut self, now: Instant) {
        self.tick += 1;
        self.waiting_since = None;
        self.begin_waiting(now);
    }

    /// The deferred state of wheel `i` once the daemon has reached its tick.
    pub fn take_due(&mut self, i: u32) -> Option<WheelState> {
        let tick = self.tick;
        self.slots.get_mut(i as usize)?.as_mut()?.deferred.take_if(|d| d.tick <= tick)
    }

    /// Back to tick 0 (a terrain reset): the wheels stay registered, nothing waits.
    pub fn reset(&mut self, now: Instant) {
        self.tick = 0;
        for w in self.slots.iter_mut().flatten() {
            w.pending = None;
            w.contacts.clear();
            w.messages = 0;
            w.load_n = 0.0;
            w.stepped = None;
            w.last_state_tick = None;
            w.deferred = None;
        }
        self.waiting_since = None;
        self.begin_waiting(now);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vti_protocol::PROTOCOL_VERSION;

    const A: u128 = 0xA;
    const B: u128 = 0xB;
    const S: Duration = Duration::from_secs(1);

    fn header(wheel: u32, tick: u64) -> ContactHeader {
        ContactHeader { version: PROTOCOL_VERSION, wheel_id: wheel, tick, count: 1, _pad: 0 }
    }

    fn state(wheel: u32, tick: u64) -> WheelState {
        WheelState { version: PROTOCOL_VERSION, wheel_id: wheel, tick, radius_m: 0.3, width_m: 0.2, ..Default::default() }
    }

    fn load(fz: f64) -> [ContactForce; 1] {
        [ContactForce { position_m: [0.1, 0.1, 0.0], force_n: [0.0, 0.0, fz] }]
    }

    /// Sends wheel `w`'s contacts for the current tick through the accept/store path.
    fn send(q: &mut Sequencer, w: u32, owner: u128, fz: f64) -> Result<(), Reject> {
        let h = header(w, q.tick());
        q.accept_contacts(&h, owner)?;
        q.store_contacts(w, h.tick, &load(fz));
        Ok(())
    }

    #[test]
    fn a_tick_is_ready_when_every_registered_wheel_has_sent_its_contacts() {
        let t0 = Instant::now();
        let mut q = Sequencer::new(4, Mode::LockStep, 1);
        assert!(!q.ready(t0), "no wheel, no tick");
        assert_eq!(q.register(None, A, 1, "a", t0), Ok(0));
        assert_eq!(q.register(Some(2), B, 2, "b", t0), Ok(2));
        send(&mut q, 0, A, -10.0).unwrap();
        assert!(!q.ready(t0), "wheel 2 is missing");
        send(&mut q, 2, B, -30.0).unwrap();
        assert!(q.ready(t0));
        let (mut out, mut loads) = (Vec::new(), [0.0; MAX_WHEELS]);
        q.take_loads(Weight::Ticks(1), &mut out, &mut loads);
        assert_eq!(out.len(), 2);
        assert_eq!(out[0].force_n[2], -10.0, "wheel-id order");
        assert_eq!((loads[0], loads[1], loads[2]), (10.0, 0.0, 30.0));
        q.finish_tick(t0);
        assert_eq!(q.tick(), 1);
        assert!(!q.ready(t0), "the next tick waits again");
        assert!(!q.had_contacts(0));
    }

    #[test]
    fn lock_step_waits_for_the_minimum_number_of_wheels_once() {
        let t0 = Instant::now();
        let mut q = Sequencer::new(4, Mode::LockStep, 2);
        q.register(None, A, 1, "a", t0).unwrap();
        send(&mut q, 0, A, -1.0).unwrap();
        assert!(!q.ready(t0), "one of two wheels: not started");
        assert_eq!(q.overdue(t0 + 100 * S, S), None, "a tick that has not begun never times out");
        q.register(None, B, 2, "b", t0).unwrap();
        send(&mut q, 1, B, -1.0).unwrap();
        assert!(q.ready(t0));
        q.finish_tick(t0);
        q.release(1, B).unwrap();
        send(&mut q, 0, A, -1.0).unwrap();
        assert!(q.ready(t0), "once started, any registered set is stepped");
    }

    #[test]
    fn contacts_for_other_ticks_twice_or_from_another_node_are_rejected() {
        let t0 = Instant::now();
        let mut q = Sequencer::new(2, Mode::LockStep, 1);
        q.register(None, A, 1, "a", t0).unwrap();
        q.register(None, B, 2, "b", t0).unwrap();
        assert_eq!(q.accept_contacts(&header(1, 0), A), Err(Reject::NotOwner { wheel: 1 }));
        assert_eq!(q.accept_contacts(&header(3, 0), A), Err(Reject::UnknownWheel { wheel: 3 }));
        assert_eq!(q.accept_contacts(&header(0, 1), A), Err(Reject::OutOfOrder { tick: 1, expected: 0 }));
        send(&mut q, 0, A, -1.0).unwrap();
        assert_eq!(q.accept_contacts(&header(0, 0), A), Err(Reject::Duplicate { tick: 0 }));
        send(&mut q, 1, B, -1.0).unwrap();
        q.finish_tick(t0);
        assert_eq!(q.accept_contacts(&header(0, 0), A), Err(Reject::Stale { tick: 0, expected: 1 }));
    }

    #[test]
    fn real_time_averages_the_messages_since_the_last_soil_step_and_refuses_older_ones() {
        let t0 = Instant::now();
        let mut q = Sequencer::new(2, Mode::RealTime, 1);
        q.register(None, A, 1, "a", t0).unwrap();
        q.accept_contacts(&header(0, 5), A).unwrap();
        q.store_contacts(0, 5, &load(-1.0));
        q.accept_contacts(&header(0, 7), A).unwrap();
        q.store_contacts(0, 7, &load(-2.0));
        assert_eq!(q.accept_contacts(&header(0, 6), A), Err(Reject::Stale { tick: 6, expected: 7 }));
        assert_eq!(q.accept_contacts(&header(0, 7), A), Err(Reject::Duplicate { tick: 7 }));
        assert!(q.had_contacts(0));
        let (mut out, mut loads) = (Vec::new(), [0.0; MAX_WHEELS]);
        q.take_loads(Weight::PerWheel, &mut out, &mut loads);
        let f: Vec<f64> = out.iter().map(|c| c.force_n[2]).collect();
        assert_eq!(f, [-0.5, -1.0], "two messages, each half of the interval");
        assert_eq!(loads[0], 1.5);
        assert_eq!(q.stepped_tick(0), Some(7), "the surface now includes tick 7");
        assert!(!q.had_contacts(0), "consumed");
        assert!(!q.ready(t0), "real time never waits for wheels");
        // Not even when a wheel's own tick happens to equal the daemon's count.
        q.store_contacts(0, 0, &load(-1.0));
        assert!(!q.ready(t0), "in real time only the clock steps");
        assert_eq!(q.overdue(t0 + 100 * S, S), None);
    }

    #[test]
    fn a_state_for_the_next_tick_is_deferred_until_the_daemon_gets_there() {
        let t0 = Instant::now();
        let mut q = Sequencer::new(2, Mode::LockStep, 1);
        q.register(None, A, 1, "a", t0).unwrap();
        q.register(None, B, 2, "b", t0).unwrap();
        assert_eq!(q.accept_state(&state(0, 0), A), Ok(StateAction::Answer));
        send(&mut q, 0, A, -1.0).unwrap();
        assert_eq!(q.accept_state(&state(0, 1), A), Ok(StateAction::Deferred), "wheel 1 is still on tick 0");
        assert_eq!(q.take_due(0), None, "not yet");
        send(&mut q, 1, B, -1.0).unwrap();
        q.finish_tick(t0);
        assert_eq!(q.take_due(0).map(|s| s.tick), Some(1));
        assert_eq!(q.take_due(0), None, "answered once");
    }

    #[test]
    fn a_state_far_ahead_is_refused_and_does_not_lock_the_wheel_out() {
        let t0 = Instant::now();
        let mut q = Sequencer::new(1, Mode::LockStep, 1);
        q.register(None, A, 1, "a", t0).unwrap();
        assert_eq!(q.accept_state(&state(0, 1000), A), Err(Reject::OutOfOrder { tick: 1000, expected: 0 }));
        assert_eq!(q.accept_state(&state(0, 0), A), Ok(StateAction::Answer), "the wheel goes on at its tick");
        assert_eq!(q.accept_state(&state(0, 0), B), Err(Reject::NotOwner { wheel: 0 }));
        q.accept_state(&state(0, 1), A).unwrap();
        assert_eq!(q.accept_state(&state(0, 0), A), Err(Reject::Stale { tick: 0, expected: 1 }));
    }

    #[test]
    fn a_silent_wheel_is_overdue_after_the_timeout_even_when_no_wheel_is_ready() {
        let t0 = Instant::now();
        let mut q = Sequencer::new(3, Mode::LockStep, 1);
        q.register(None, A, 1, "a", t0).unwrap();
        q.register(None, B, 2, "b", t0).unwrap();
        assert!(!q.ready(t0));
        assert_eq!(q.overdue(t0 + S / 2, S), None, "within the timeout");
        assert_eq!(q.overdue(t0 + 2 * S, S), Some((2 * S, vec![0, 1])), "nobody sent anything: both named");
        send(&mut q, 1, B, -1.0).unwrap();
        assert_eq!(q.overdue(t0 + 2 * S, S).map(|m| m.1), Some(vec![0]), "only the silent one");
        // Its client went away: releasing it completes the tick for the other wheel.
        let gone = q.release_where(|w| w.owner == A);
        assert_eq!(gone.len(), 1);
        assert_eq!(gone[0].0, 0);
        assert!(q.ready(t0 + 2 * S));
        q.finish_tick(t0 + 2 * S);
        assert_eq!(q.overdue(t0 + 2 * S + S / 2, S), None, "the wait restarts with each tick");
    }

    #[test]
    fn every_wheel_released_stops_the_wait() {
        let t0 = Instant::now();
        let mut q = Sequencer::new(2, Mode::LockStep, 1);
        q.register(None, A, 1, "a", t0).unwrap();
        assert!(q.overdue(t0 + 2 * S, S).is_some());
        assert!(q.release(0, B).is_err(), "not B's wheel");
        q.release(0, A).unwrap();
        assert_eq!(q.overdue(t0 + 2 * S, S), None);
        assert_eq!(q.release(0, A).unwrap_err(), Refusal::NotRegistered);
        // A new wheel waits from its registration, not from the old wait.
        q.register(None, B, 2, "b", t0 + 10 * S).unwrap();
        assert_eq!(q.overdue(t0 + 10 * S + S / 2, S), None);
    }

    #[test]
    fn register_refusals_name_the_reason() {
        let t0 = Instant::now();
        let mut q = Sequencer::new(2, Mode::LockStep, 1);
        q.register(Some(1), A, 7, "first", t0).unwrap();
        assert_eq!(q.register(Some(1), B, 2, "b", t0), Err(Refusal::Taken { by: "client 'first' (pid 7) wheel 1".into() }));
        assert_eq!(q.register(Some(2), B, 2, "b", t0), Err(Refusal::NoSuchId { max: 2 }));
        assert_eq!(q.register(None, B, 2, "b", t0), Ok(0));
        assert_eq!(q.register(None, B, 2, "b", t0), Err(Refusal::Full { max: 2 }));
        assert!(q.owns_any(A) && q.owns_any(B) && !q.owns_any(0xC));
    }

    #[test]
    fn reset_goes_back_to_tick_zero_and_keeps_the_wheels() {
        let t0 = Instant::now();
        let mut q = Sequencer::new(1, Mode::LockStep, 1);
        q.register(None, A, 1, "a", t0).unwrap();
        for _ in 0..3 {
            send(&mut q, 0, A, -1.0).unwrap();
            assert!(q.ready(t0));
            q.finish_tick(t0);
        }
        q.accept_state(&state(0, 3), A).unwrap();
        q.reset(t0);
        assert_eq!(q.tick(), 0);
        assert_eq!(q.registered(), 1);
        assert_eq!(q.accept_state(&state(0, 0), A), Ok(StateAction::Answer), "old ticks forgotten");
    }

    #[test]
    fn combined_loads_deliver_the_impulse_of_the_vehicle_ticks() {
        let t0 = Instant::now();
        let mut q = Sequencer::new(4, Mode::LockStep, 1);
        q.register(None, A, 1, "a", t0).unwrap();
        q.register(None, B, 2, "b", t0).unwrap();
        let (dt, n) = (1e-3, 4u32);
        let mut impulse = [0.0f64; 2];
        for k in 0..n {
            for (w, owner) in [(0, A), (1, B)] {
                let fz = -(100.0 + 10.0 * k as f64 + 1000.0 * w as f64);
                send(&mut q, w, owner, fz).unwrap();
                impulse[w as usize] += fz * dt;
            }
            assert!(q.ready(t0));
            q.finish_tick(t0);
        }
        let (mut out, mut loads) = (Vec::new(), [0.0; MAX_WHEELS]);
        q.take_loads(Weight::Ticks(n), &mut out, &mut loads);
        assert_eq!(out.len(), 2 * n as usize, "every tick's contacts, wheel-id order");
        let soil_dt = n as f64 * dt;
        let wheel0: f64 = out[..n as usize].iter().map(|c| c.force_n[2] * soil_dt).sum();
        let wheel1: f64 = out[n as usize..].iter().map(|c| c.force_n[2] * soil_dt).sum();
        approx::assert_relative_eq!(wheel0, impulse[0], max_relative = 1e-14);
        approx::assert_relative_eq!(wheel1, impulse[1], max_relative = 1e-14);
        approx::assert_relative_eq!(loads[0], 115.0, max_relative = 1e-14);
        assert_eq!(q.stepped_tick(1), Some(3));
        q.take_loads(Weight::Ticks(n), &mut out, &mut loads);
        assert!(out.is_empty(), "consumed once");
    }

    #[test]
    fn a_wheel_that_joins_mid_interval_carries_only_its_own_ticks_in_lock_step() {
        let t0 = Instant::now();
        let mut q = Sequencer::new(4, Mode::LockStep, 1);
        q.register(None, A, 1, "a", t0).unwrap();
        send(&mut q, 0, A, -8.0).unwrap();
        q.finish_tick(t0);
        q.register(None, B, 2, "b", t0).unwrap();
        send(&mut q, 0, A, -8.0).unwrap();
        send(&mut q, 1, B, -8.0).unwrap();
        q.finish_tick(t0);
        let (mut out, mut loads) = (Vec::new(), [0.0; MAX_WHEELS]);
        q.take_loads(Weight::Ticks(2), &mut out, &mut loads);
        assert_eq!((loads[0], loads[1]), (8.0, 4.0), "wheel 1 pressed for one of the two ticks");
    }
}
