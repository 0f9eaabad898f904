//! One FMU instance: its variables, its connection to the daemon and its tire; what a
//! `doStep` does. Safe Rust: the FMI C functions of [`crate::fmi3`] and [`crate::fmi2`] are
//! thin wrappers around it.

use crate::model::{self, vr, Causality, Start, TireKind, Type, Var};
use iceoryx2::prelude::ipc;
use std::time::Duration;
use vti_client::{Client, ClientError, ContactPoint, Patch, WheelState, PROTOCOL_VERSION};
use vti_tire::{FlexTire, FlexTireSpec, Pose, RigidTire, RigidTireSpec, TireForces, TireSpecError, TractionParams};

/// Why a call failed; the FMI layer logs it and returns an error status.
#[derive(Debug, thiserror::Error)]
pub enum FmuError {
    /// A call the FMI state machine or the variable table does not allow.
    #[error("{0}")]
    Usage(String),
    /// An input or parameter value that cannot be used.
    #[error("{name} = {value}: {why}")]
    Value { name: &'static str, value: f64, why: &'static str },
    /// The tire's geometry or the traction parameters.
    #[error("tire parameters: {0}")]
    Tire(#[from] TireSpecError),
    /// The daemon: not there, another protocol, a timeout, a rejection.
    #[error(transparent)]
    Client(#[from] ClientError),
}

/// Where the instance is in the FMI state machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    Instantiated,
    Initialization,
    Step,
    Terminated,
    /// A step failed: only Reset, Terminate and FreeInstance are allowed.
    Failed,
}

/// The tire of a wheel.
#[derive(Debug)]
enum Tire {
    Rigid(RigidTire),
    Flex(FlexTire),
}

impl Tire {
    fn contact(&mut self, traction: &TractionParams, patch: &Patch, pose: &Pose, dt_s: f64) -> TireForces {
        match self {
            Tire::Rigid(t) => t.contact(traction, patch, pose, dt_s),
            Tire::Flex(t) => t.contact(traction, patch, pose, dt_s),
        }
    }

    /// The radius the daemon cuts the patch for (lugs included).
    fn outer_radius_m(&self) -> f64 {
        match self {
            Tire::Rigid(t) => t.outer_radius_m(),
            Tire::Flex(t) => t.spec().radius_m,
        }
    }

    /// The rolling radius of the slip definition: the carcass.
    fn carcass_radius_m(&self) -> f64 {
        match self {
            Tire::Rigid(t) => t.spec().radius_m,
            Tire::Flex(t) => t.spec().radius_m,
        }
    }

    fn width_m(&self) -> f64 {
        match self {
            Tire::Rigid(t) => t.spec().width_m,
            Tire::Flex(t) => t.spec().width_m,
        }
    }

    /// Distance from the centre down to the tire's lowest point after the last contact.
    fn lowest_point_m(&self) -> f64 {
        match self {
            Tire::Rigid(t) => t.outer_radius_m(),
            Tire::Flex(t) => t.spec().radius_m - t.max_deflection_m(),
        }
    }
}

/// The connection of a wheel to its daemon.
#[derive(Debug)]
struct Link {
    client: Client<ipc::Service>,
    wheel: u32,
    next_tick: u64,
    first_tick: u64,
    tire: Tire,
    traction: TractionParams,
    real_time: bool,
    step_timeout: Duration,
}

/// The heading and spin of a wheel orientation (a unit quaternion w, x, y, z turning the wheel
/// frame — x forward, y the spin axis, z up — into the world frame), decomposed as a turn
/// about world z by the heading after a turn about the wheel's y by the spin; camber is
/// ignored. Also the spin axis in the world frame.
pub fn heading_and_spin(q: [f64; 4]) -> Option<(f64, f64, [f64; 3])> {
    let n = q.iter().map(|c| c * c).sum::<f64>().sqrt();
    if !n.is_finite() || n < 1e-6 {
        return None;
    }
    let [w, x, y, z] = q.map(|c| c / n);
    let ex = [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z), 2.0 * (x * z - w * y)];
    let ey = [2.0 * (x * y - w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z + w * x)];
    let heading = (-ey[0]).atan2(ey[1]);
    let (s, c) = heading.sin_cos();
    let spin = (-ex[2]).atan2(ex[0] * c + ex[1] * s);
    Some((heading, spin, ey))
}

/// Longitudinal slip (ω r − v) / max(|ω r|, |v|) (the paper's 1 − v / (ω r) when driving,
/// −(1 − ω r / v) when braking; 0 at rest).
pub fn slip(spin_rate_rad_s: f64, radius_m: f64, forward_speed_m_s: f64) -> f64 {
    let (wr, v) = (spin_rate_rad_s * radius_m, forward_speed_m_s);
    let scale = wr.abs().max(v.abs());
    if scale > 1e-9 {
        (wr - v) / scale
    } else {
        0.0
    }
}

/// The highest surface on the line from the wheel centre to one outer radius ahead along
/// `forward` (16 samples, those inside the patch): the soil the wheel drives into, undisturbed
/// on a first pass. `None` when no sample lies on the patch.
pub fn surface_ahead(patch: &Patch, centre: [f64; 3], forward: [f64; 2], reach_m: f64) -> Option<f64> {
    (0..=16)
        .filter_map(|i| {
            let d = reach_m * i as f64 / 16.0;
            patch.road(centre[0] + d * forward[0], centre[1] + d * forward[1]).map(|r| r.height_m)
        })
        .reduce(f64::max)
}

/// The extent of contact points along `forward` (a horizontal unit vector), m; 0 without any.
pub fn patch_length(contacts: &[ContactPoint], forward: [f64; 2]) -> f64 {
    let along = contacts.iter().map(|p| p.position_m[0] * forward[0] + p.position_m[1] * forward[1]);
    let (lo, hi) = along.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), a| (lo.min(a), hi.max(a)));
    if hi >= lo {
        hi - lo
    } else {
        0.0
    }
}

/// The inputs of a step, in value-reference order (1 ..= 13).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inputs {
    pub position_m: [f64; 3],
    pub orientation_wxyz: [f64; 4],
    pub velocity_m_s: [f64; 3],
    pub angular_velocity_rad_s: [f64; 3],
}

/// One wheel FMU instance.
#[derive(Debug)]
pub struct Wheel {
    /// The FMU instance's name (from the importer), used as the bus node's name.
    pub name: String,
    phase: Phase,
    /// Every non-string variable's value, in the order of [`model::variables`].
    values: Vec<f64>,
    daemon_instance: String,
    link: Option<Link>,
    time_s: f64,
    step_size_s: Option<f64>,
    /// Messages for the importer's log (category, text), drained by the FMI layer.
    notes: Vec<(&'static str, String)>,
}

/// The position in [`model::variables`] of a value reference (a table built once: the
/// getters and `doStep` look variables up many times a step).
fn index(vr: u32) -> Option<usize> {
    static BY_VR: std::sync::OnceLock<Vec<Option<usize>>> = std::sync::OnceLock::new();
    let table = BY_VR.get_or_init(|| {
        let vars = model::variables();
        let mut t = vec![None; vars.iter().map(|v| v.vr as usize + 1).max().unwrap_or(0)];
        for (i, v) in vars.iter().enumerate() {
            t[v.vr as usize] = Some(i);
        }
        t
    });
    table.get(vr as usize).copied().flatten()
}

fn lookup(vr: u32) -> Result<(usize, &'static Var), FmuError> {
    let i = index(vr).ok_or_else(|| FmuError::Usage(format!("no variable has value reference {vr}")))?;
    Ok((i, &model::variables()[i]))
}

/// The variable of `vr`, where its type is one of `types` (the first names the call's type).
fn lookup_typed(vr: u32, types: &[Type]) -> Result<(usize, &'static Var), FmuError> {
    let (i, v) = lookup(vr)?;
    if types.contains(&v.ty) {
        Ok((i, v))
    } else {
        Err(FmuError::Usage(format!("`{}` (value reference {vr}) is {}, not {}", v.name, type_name(v.ty), type_name(types[0]))))
    }
}

fn type_name(ty: Type) -> &'static str {
    match ty {
        Type::Float64 => "Float64",
        Type::Int32 => "Int32",
        Type::Enum => "Enumeration",
        Type::Boolean => "Boolean",
        Type::String => "String",
    }
}

impl Wheel {
    pub fn new(name: &str) -> Wheel {
        let mut w = Wheel {
            name: name.to_string(),
            phase: Phase::Instantiated,
            values: Vec::new(),
            daemon_instance: String::new(),
            link: None,
            time_s: 0.0,
            step_size_s: None,
            notes: Vec::new(),
        };
        w.set_starts();
        w
    }

    fn set_starts(&mut self) {
        self.values = model::variables().iter().map(|v| if let Start::Num(x) = v.start { x } else { 0.0 }).collect();
        self.daemon_instance = match model::var(vr::INSTANCE).map(|v| v.start) {
            Some(Start::Text(s)) => s.to_string(),
            _ => String::new(),
        };
    }

    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// The messages since the last call, for the importer's log.
    pub fn take_notes(&mut self) -> Vec<(&'static str, String)> {
        std::mem::take(&mut self.notes)
    }

    fn value(&self, vr: u32) -> f64 {
        index(vr).map_or(f64::NAN, |i| self.values[i])
    }

    /// A variable's value, where its type is one of `types`.
    pub fn get(&self, vr: u32, types: &[Type]) -> Result<f64, FmuError> {
        let (i, _) = lookup_typed(vr, types)?;
        Ok(if vr == vr::TIME { self.time_s } else { self.values[i] })
    }

    fn settable(&self, v: &Var) -> Result<(), FmuError> {
        let ok = match v.causality {
            Causality::Parameter => matches!(self.phase, Phase::Instantiated | Phase::Initialization),
            Causality::Input => matches!(self.phase, Phase::Instantiated | Phase::Initialization | Phase::Step),
            Causality::Output | Causality::Independent => false,
        };
        if ok {
            return Ok(());
        }
        let when = match v.causality {
            Causality::Output | Causality::Independent => "by the importer (it is computed)",
            Causality::Parameter => "after initialization (a fixed parameter)",
            Causality::Input => "after the instance terminated or failed",
        };
        Err(FmuError::Usage(format!("`{}` cannot be set {when}", v.name)))
    }

    /// Sets a variable whose type is one of `types`.
    pub fn set(&mut self, vr: u32, types: &[Type], x: f64) -> Result<(), FmuError> {
        let (i, v) = lookup_typed(vr, types)?;
        self.settable(v)?;
        let bad = |why| Err(FmuError::Value { name: v.name, value: x, why });
        match v.ty {
            Type::Enum if TireKind::from_value(x as i64).is_none() || x.fract() != 0.0 => {
                return bad("not a tire kind (1 rigid_lugged, 2 rigid_smooth, 3 flexible)")
            }
            Type::Float64 if !x.is_finite() => return bad("must be finite"),
            _ => {}
        }
        self.values[i] = x;
        Ok(())
    }

    pub fn get_string(&self, vr: u32) -> Result<&str, FmuError> {
        lookup_typed(vr, &[Type::String])?;
        Ok(&self.daemon_instance)
    }

    pub fn set_string(&mut self, vr: u32, s: &str) -> Result<(), FmuError> {
        let (_, v) = lookup_typed(vr, &[Type::String])?;
        self.settable(v)?;
        if s.is_empty() || s.len() > 64 || !s.chars().all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c)) {
            return Err(FmuError::Usage(format!("instance = {s:?}: 1 to 64 characters of A-Z a-z 0-9 - _ .")));
        }
        self.daemon_instance = s.to_string();
        Ok(())
    }

    pub fn enter_initialization(&mut self, start_time_s: f64) -> Result<(), FmuError> {
        if self.phase != Phase::Instantiated {
            return Err(FmuError::Usage(format!("EnterInitializationMode in phase {:?}", self.phase)));
        }
        self.time_s = start_time_s;
        self.phase = Phase::Initialization;
        Ok(())
    }

    fn tire(&self) -> Result<Tire, FmuError> {
        let kind = TireKind::from_value(self.value(vr::TIRE) as i64).unwrap_or(TireKind::RigidLugged);
        let (radius_m, width_m, point_spacing_m) = (self.value(vr::RADIUS), self.value(vr::WIDTH), self.value(vr::POINT_SPACING));
        Ok(match kind {
            TireKind::RigidLugged | TireKind::RigidSmooth => {
                let lugs = self.value(vr::LUGS);
                if !(0.0..=200.0).contains(&lugs) {
                    return Err(FmuError::Value { name: "lugs", value: lugs, why: "0 ≤ lugs ≤ 200" });
                }
                let smooth = kind == TireKind::RigidSmooth;
                Tire::Rigid(RigidTire::new(RigidTireSpec {
                    radius_m,
                    width_m,
                    lugs: if smooth { 0 } else { lugs as u32 },
                    lug_height_m: if smooth { 0.0 } else { self.value(vr::LUG_HEIGHT) },
                    lug_width_m: self.value(vr::LUG_WIDTH),
                    chevron_deg: self.value(vr::CHEVRON),
                    point_spacing_m,
                })?)
            }
            TireKind::Flexible => Tire::Flex(FlexTire::new(FlexTireSpec {
                radius_m,
                width_m,
                radial_stiffness_pa_m: self.value(vr::RADIAL_STIFFNESS),
                radial_damping_pa_s_m: self.value(vr::RADIAL_DAMPING),
                max_deflection_m: self.value(vr::MAX_DEFLECTION),
                point_spacing_m,
            })?),
        })
    }

    /// Connects to the daemon and registers the wheel.
    pub fn exit_initialization(&mut self) -> Result<(), FmuError> {
        if self.phase != Phase::Initialization {
            return Err(FmuError::Usage(format!("ExitInitializationMode in phase {:?}", self.phase)));
        }
        let tire = self.tire()?;
        let traction = TractionParams {
            rubber_friction: self.value(vr::RUBBER_FRICTION),
            interlock_velocity_m_s: self.value(vr::INTERLOCK_VELOCITY),
            unit_weight_n_m3: self.value(vr::UNIT_WEIGHT),
            damping_scale: self.value(vr::DAMPING_SCALE),
        };
        traction.validate()?;
        let timeout = |vr, name| {
            let s = self.value(vr);
            if s.is_finite() && s > 0.0 && s <= 3600.0 {
                Ok(Duration::from_secs_f64(s))
            } else {
                Err(FmuError::Value { name, value: s, why: "0 < timeout ≤ 3600 s" })
            }
        };
        let (connect, step) = (timeout(vr::CONNECT_TIMEOUT, "connect_timeout")?, timeout(vr::STEP_TIMEOUT, "step_timeout")?);
        let wanted = self.value(vr::WHEEL_ID);
        let wanted = if wanted < 0.0 { None } else { Some(wanted as u32) };
        let node: String = format!("fmu-{}", self.name)
            .chars()
            .map(|c| if c.is_ascii_alphanumeric() || "-_".contains(c) { c } else { '_' })
            .take(60)
            .collect();
        let mut client = Client::<ipc::Service>::connect(&self.daemon_instance, &node, connect)?;
        let reg = client.register(wanted, connect)?;
        self.notes.push((
            "logEvents",
            format!("connected to VTI daemon '{}', wheel {} from tick {}", self.daemon_instance, reg.wheel_id, reg.start_tick),
        ));
        self.set_out(vr::WHEEL, reg.wheel_id as f64);
        self.link = Some(Link {
            client,
            wheel: reg.wheel_id,
            next_tick: reg.start_tick,
            first_tick: reg.start_tick,
            tire,
            traction,
            real_time: self.value(vr::REAL_TIME) != 0.0,
            step_timeout: step,
        });
        self.phase = Phase::Step;
        Ok(())
    }

    fn set_out(&mut self, vr: u32, x: f64) {
        if let Some(i) = index(vr) {
            self.values[i] = x;
        }
    }

    fn inputs(&self) -> Inputs {
        let u = |k: u32| self.value(vr::INPUT_FIRST + k);
        Inputs {
            position_m: [u(0), u(1), u(2)],
            orientation_wxyz: [u(3), u(4), u(5), u(6)],
            velocity_m_s: [u(7), u(8), u(9)],
            angular_velocity_rad_s: [u(10), u(11), u(12)],
        }
    }

    /// One communication step: the wheel state at `t_s` (this step's inputs) to the daemon,
    /// the patch back, the tire's contact over `h_s`, its contacts to the daemon; outputs.
    pub fn do_step(&mut self, t_s: f64, h_s: f64) -> Result<(), FmuError> {
        if self.phase != Phase::Step {
            return Err(FmuError::Usage(format!("DoStep in phase {:?} (initialize first; after an error, reset)", self.phase)));
        }
        let dt = TireSpecError::check_dt(h_s).map_err(|_| FmuError::Value {
            name: "communicationStepSize",
            value: h_s,
            why: "0 < step ≤ 1 s",
        })?;
        if let Some(prev) = self.step_size_s {
            if (prev - dt).abs() > 1e-9 * prev {
                self.notes.push((
                    "logStatusWarning",
                    format!("the step size changed from {prev} s to {dt} s: the daemon steps the soil with its own dt_s"),
                ));
            }
        }
        self.step_size_s = Some(dt);
        match self.step(t_s, dt) {
            Ok(()) => {
                self.time_s = t_s + dt;
                Ok(())
            }
            Err(e) => {
                self.phase = Phase::Failed;
                Err(e)
            }
        }
    }

    fn step(&mut self, t_s: f64, dt: f64) -> Result<(), FmuError> {
        let Inputs { position_m: pos, orientation_wxyz: q, velocity_m_s: v, angular_velocity_rad_s: omega } = self.inputs();
        let (heading, spin, axis) = heading_and_spin(q).ok_or(FmuError::Value {
            name: "q_w, q_x, q_y, q_z",
            value: q.iter().map(|c| c * c).sum::<f64>().sqrt(),
            why: "the orientation quaternion's norm must be finite and > 0",
        })?;
        let spin_rate = omega[0] * axis[0] + omega[1] * axis[1] + omega[2] * axis[2];
        let pose =
            Pose { centre_m: pos, spin_angle_rad: spin, velocity_m_s: v, spin_rate_rad_s: spin_rate, heading_rad: heading };
        pose.validate()?;
        let previous_total = self.value(vr::ENERGY_TOTAL);
        let link = self.link.as_mut().ok_or_else(|| FmuError::Usage("not connected".into()))?;
        let tick = link.next_tick;
        let state = WheelState {
            version: PROTOCOL_VERSION,
            wheel_id: link.wheel,
            tick,
            sim_time_s: t_s,
            position_m: pos,
            orientation_wxyz: q,
            linear_velocity_m_s: v,
            angular_velocity_rad_s: omega,
            radius_m: link.tire.outer_radius_m(),
            width_m: link.tire.width_m(),
        };
        link.client.send_wheel_state(&state)?;
        let patch = link.client.wait_patch(link.wheel, tick, link.step_timeout)?;
        let soil_step = patch.header.soil_step;
        let forces = link.tire.contact(&link.traction, patch, &pose, dt);
        let (c, s) = (heading.cos(), heading.sin());
        let lowest = pos[2] - link.tire.lowest_point_m();
        let r_out = link.tire.outer_radius_m();
        let sinkage = surface_ahead(patch, pos, [c, s], r_out).map_or(0.0, |h| (h - lowest).max(0.0));
        // (energy J of the soil steps this step saw, the newest message)
        let reported = if link.real_time {
            // Every soil step since the last doStep, however many came (a slow step may see
            // several), each once.
            link.client.poll()?;
            link.client.take_energy(link.wheel)
        } else if tick > link.first_tick {
            let e = link.client.wait_energy(link.wheel, tick - 1, link.step_timeout)?;
            Some((e.energy_step_j, e))
        } else {
            None
        };
        let energy = reported.map_or(0.0, |(j, _)| j);
        let energy_total = reported.map_or(previous_total, |(_, e)| e.energy_total_j);
        link.client.send_contacts(link.wheel, tick, &forces.contacts)?;
        link.next_tick += 1;
        let slip = slip(spin_rate, link.tire.carcass_radius_m(), v[0] * c + v[1] * s);
        let length = patch_length(&forces.contacts, [c, s]);
        let outputs = [
            (vr::FX, forces.spindle_force_n[0]),
            (vr::FY, forces.spindle_force_n[1]),
            (vr::FZ, forces.spindle_force_n[2]),
            (vr::MX, forces.spindle_moment_nm[0]),
            (vr::MY, forces.spindle_moment_nm[1]),
            (vr::MZ, forces.spindle_moment_nm[2]),
            (vr::SINKAGE, sinkage),
            (vr::SLIP, slip),
            (vr::PATCH_LENGTH, length),
            (vr::ENERGY, energy),
            (vr::ENERGY_TOTAL, energy_total),
            (vr::BULLDOZING, forces.bulldozing_n),
            (vr::CONTACT_POINTS, forces.contacts.len() as f64),
            (vr::SOIL_STEP, soil_step.min(i32::MAX as u64) as f64),
        ];
        for (vr, x) in outputs {
            self.set_out(vr, x);
        }
        Ok(())
    }

    /// Releases the wheel (the daemon stops waiting for it).
    pub fn terminate(&mut self) -> Result<(), FmuError> {
        let link = self.link.take();
        self.phase = Phase::Terminated;
        if let Some(mut link) = link {
            let timeout = link.step_timeout;
            link.client.release_wheel(link.wheel, timeout)?;
            self.notes.push(("logEvents", format!("released wheel {}", link.wheel)));
        }
        Ok(())
    }

    /// Back to the state after instantiation: the wheel released, every variable at its start.
    pub fn reset(&mut self) -> Result<(), FmuError> {
        let released = self.terminate();
        self.set_starts();
        self.time_s = 0.0;
        self.step_size_s = None;
        self.phase = Phase::Instantiated;
        released
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    fn quat(heading: f64, spin: f64) -> [f64; 4] {
        // q = q_z(heading) · q_y(spin)
        let (cz, sz) = ((0.5 * heading).cos(), (0.5 * heading).sin());
        let (cy, sy) = ((0.5 * spin).cos(), (0.5 * spin).sin());
        [cz * cy, -sz * sy, cz * sy, sz * cy]
    }

    #[test]
    fn heading_and_spin_invert_the_turns_they_are_made_of() {
        for &h in &[0.0, 0.3, -1.2, 2.9, std::f64::consts::FRAC_PI_2] {
            for &s in &[0.0, 0.7, -2.5, 3.0] {
                let (h2, s2, axis) = heading_and_spin(quat(h, s)).unwrap();
                assert_abs_diff_eq!(h2, h, epsilon = 1e-12);
                assert_abs_diff_eq!(s2, s, epsilon = 1e-12);
                assert_abs_diff_eq!(axis[0], -h.sin(), epsilon = 1e-12);
                assert_abs_diff_eq!(axis[1], h.cos(), epsilon = 1e-12);
                assert_abs_diff_eq!(axis[2], 0.0, epsilon = 1e-12);
            }
        }
        // The reference client's spin-only quaternion, and a scaled one.
        let s: f64 = 0.4;
        let (h, s2, _) = heading_and_spin([2.0 * (0.5 * s).cos(), 0.0, 2.0 * (0.5 * s).sin(), 0.0]).unwrap();
        assert_eq!(h, 0.0);
        assert_abs_diff_eq!(s2, s, epsilon = 1e-15);
        assert!(heading_and_spin([0.0; 4]).is_none());
        assert!(heading_and_spin([f64::NAN, 0.0, 0.0, 1.0]).is_none());
    }

    #[test]
    fn slip_is_the_papers_when_driving_and_bounded() {
        let (v, r, s) = (0.67056, 0.6, 0.15);
        assert_abs_diff_eq!(slip(v / ((1.0 - s) * r), r, v), s, epsilon = 1e-12);
        assert_abs_diff_eq!(slip(0.0, r, 1.0), -1.0, epsilon = 1e-15);
        assert_abs_diff_eq!(slip(1.0, r, 0.0), 1.0, epsilon = 1e-15);
        assert_eq!(slip(0.0, r, 0.0), 0.0);
        assert_abs_diff_eq!(slip(1.0 / r, r, 1.0), 0.0, epsilon = 1e-15);
    }

    #[test]
    fn patch_length_is_the_extent_along_the_heading() {
        let p = |x: f64, y: f64| ContactPoint { position_m: [x, y, 0.0], ..Default::default() };
        let pts = [p(1.0, 0.0), p(1.3, 5.0), p(0.9, -2.0)];
        assert_abs_diff_eq!(patch_length(&pts, [1.0, 0.0]), 0.4, epsilon = 1e-12);
        assert_abs_diff_eq!(patch_length(&pts, [0.0, 1.0]), 7.0, epsilon = 1e-12);
        assert_eq!(patch_length(&[], [1.0, 0.0]), 0.0);
    }

    #[test]
    fn variables_obey_their_types_causality_and_phase() {
        let mut w = Wheel::new("t");
        assert_eq!(w.get(vr::RADIUS, &[Type::Float64]).unwrap(), RigidTireSpec::default().radius_m);
        w.set(vr::RADIUS, &[Type::Float64], 0.5).unwrap();
        assert_eq!(w.get(vr::RADIUS, &[Type::Float64]).unwrap(), 0.5);
        let e = w.set(vr::FX, &[Type::Float64], 1.0).unwrap_err().to_string();
        assert!(e.contains("F_x") && e.contains("computed"), "{e}");
        let e = w.get(vr::LUGS, &[Type::Float64]).unwrap_err().to_string();
        assert!(e.contains("lugs") && e.contains("Int32"), "{e}");
        let e = w.set(vr::TIRE, &[Type::Enum], 7.0).unwrap_err().to_string();
        assert!(e.contains("tire = 7"), "{e}");
        let e = w.set(vr::INPUT_FIRST, &[Type::Float64], f64::NAN).unwrap_err().to_string();
        assert!(e.contains("pos_x") && e.contains("finite"), "{e}");
        assert!(w.get(999, &[Type::Float64]).unwrap_err().to_string().contains("999"));
        assert!(w.set_string(vr::INSTANCE, "bad name!").is_err());
        w.set_string(vr::INSTANCE, "rig-2").unwrap();
        assert_eq!(w.get_string(vr::INSTANCE).unwrap(), "rig-2");
        // A bad tire is refused at initialization, naming the parameter.
        w.set(vr::WIDTH, &[Type::Float64], 5.0).unwrap();
        w.enter_initialization(0.0).unwrap();
        let e = w.exit_initialization().unwrap_err().to_string();
        assert!(e.contains("width_m"), "{e}");
        // Parameters are fixed after initialization; reset restores the starts.
        w.phase = Phase::Step;
        assert!(w.set(vr::RADIUS, &[Type::Float64], 0.4).unwrap_err().to_string().contains("fixed"));
        w.set(vr::INPUT_FIRST + 2, &[Type::Float64], 0.3).unwrap();
        w.reset().unwrap();
        assert_eq!(w.get(vr::WIDTH, &[Type::Float64]).unwrap(), RigidTireSpec::default().width_m);
        assert_eq!(w.get_string(vr::INSTANCE).unwrap(), "default");
        assert_eq!(w.phase(), Phase::Instantiated);
        assert!(w.do_step(0.0, 0.05).unwrap_err().to_string().contains("initialize first"));
    }
}
