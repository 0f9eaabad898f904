//! The rigid lugged reference tire: its surface as points (carcass and chevron lugs), their
//! contact with the latest patch through the traction model, and the spindle force and moment.

use crate::traction::{bulldozing_force, point_force, ContactSample, TractionParams};
use serde::{Deserialize, Serialize};
use vti_client::{ContactPoint, Patch, RoadSample};

/// Geometry of the rigid tire (PHYSICS.md §1 defaults: a project choice, the paper gives none).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RigidTireSpec {
    /// Carcass radius, m.
    pub radius_m: f64,
    /// Width, m.
    pub width_m: f64,
    /// Number of lugs.
    pub lugs: u32,
    /// Lug height above the carcass, m.
    pub lug_height_m: f64,
    /// Lug width along the circumference, m.
    pub lug_width_m: f64,
    /// Chevron angle of the lugs, degrees (0: straight across).
    pub chevron_deg: f64,
    /// Spacing of the surface points, m (about the terrain's grid spacing).
    pub point_spacing_m: f64,
}

impl Default for RigidTireSpec {
    fn default() -> Self {
        RigidTireSpec {
            radius_m: 0.6,
            width_m: 0.3,
            lugs: 16,
            lug_height_m: 0.025,
            lug_width_m: 0.03,
            chevron_deg: 45.0,
            point_spacing_m: 0.0254,
        }
    }
}

/// Why a tire spec, a pose or the interface parameters are refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("tire `{field}` = {value}: {allowed}")]
pub struct TireSpecError {
    pub field: &'static str,
    pub value: f64,
    pub allowed: &'static str,
}

impl TireSpecError {
    /// `Ok` where `ok`, else the error naming the field, its value and what is allowed.
    pub(crate) fn check(field: &'static str, value: f64, ok: bool, allowed: &'static str) -> Result<(), TireSpecError> {
        if ok {
            Ok(())
        } else {
            Err(TireSpecError { field, value, allowed })
        }
    }

    /// A contact's time step: 0 < dt_s ≤ 1 s.
    pub fn check_dt(dt_s: f64) -> Result<f64, TireSpecError> {
        TireSpecError::check("dt_s", dt_s, dt_s.is_finite() && dt_s > 0.0 && dt_s <= 1.0, "0 < dt_s ≤ 1").map(|()| dt_s)
    }

    /// The checks every tire's geometry passes: radius, width, point spacing.
    pub(crate) fn check_wheel(radius_m: f64, width_m: f64, point_spacing_m: f64) -> Result<(), TireSpecError> {
        let check = TireSpecError::check;
        check("radius_m", radius_m, radius_m.is_finite() && (0.05..=3.0).contains(&radius_m), "0.05 ≤ radius_m ≤ 3")?;
        check("width_m", width_m, width_m.is_finite() && (0.02..=2.0).contains(&width_m), "0.02 ≤ width_m ≤ 2")?;
        let s = point_spacing_m;
        check("point_spacing_m", s, s.is_finite() && (0.002..=0.2).contains(&s), "0.002 ≤ point_spacing_m ≤ 0.2")
    }
}

/// One point of the tire surface, in the wheel frame (angle about the spindle from straight
/// down, positive toward +x; lateral offset y).
#[derive(Debug, Clone, Copy, PartialEq)]
struct SurfacePoint {
    angle_rad: f64,
    y_m: f64,
    radius_m: f64,
    area_m2: f64,
    lug: bool,
}

/// The spindle's pose and velocities at a tick.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose {
    /// Spindle centre, m.
    pub centre_m: [f64; 3],
    /// Rotation angle about +y (rolling forward is positive), rad.
    pub spin_angle_rad: f64,
    /// Spindle velocity, m/s.
    pub velocity_m_s: [f64; 3],
    /// Spin rate about the wheel's axle, rad/s (rolling forward is positive).
    pub spin_rate_rad_s: f64,
    /// Heading: the wheel's forward direction, counter-clockwise from +x about +z, rad (0:
    /// rolling along +x, the axle along +y). The wheel stays upright (no camber).
    pub heading_rad: f64,
}

impl Pose {
    /// Every value finite (a NaN pose would give NaN forces).
    pub fn validate(&self) -> Result<(), TireSpecError> {
        let named = [
            ("centre_m", self.centre_m[0]),
            ("centre_m", self.centre_m[1]),
            ("centre_m", self.centre_m[2]),
            ("velocity_m_s", self.velocity_m_s[0]),
            ("velocity_m_s", self.velocity_m_s[1]),
            ("velocity_m_s", self.velocity_m_s[2]),
            ("spin_angle_rad", self.spin_angle_rad),
            ("spin_rate_rad_s", self.spin_rate_rad_s),
            ("heading_rad", self.heading_rad),
        ];
        named.into_iter().try_for_each(|(field, v)| TireSpecError::check(field, v, v.is_finite(), "must be finite"))
    }

    /// The wheel frame at this pose, for placing the tire's points (its trigonometry once).
    pub(crate) fn frame(&self) -> Frame {
        let (sin, cos) = self.heading_rad.sin_cos();
        Frame { sin, cos, spin: self.spin_rate_rad_s, velocity: self.velocity_m_s }
    }
}

/// A pose's wheel frame: forward (cos, sin, 0), lateral (−sin, cos, 0), up (0, 0, 1).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Frame {
    sin: f64,
    cos: f64,
    spin: f64,
    velocity: [f64; 3],
}

impl Frame {
    /// The world offset from the spindle of wheel-frame offset `d` (forward, lateral, up).
    pub(crate) fn offset(&self, d: [f64; 3]) -> [f64; 3] {
        let (s, c) = (self.sin, self.cos);
        [c * d[0] - s * d[1], s * d[0] + c * d[1], d[2]]
    }

    /// The world offset of `d` and the velocity the spin gives it (ω × w, ω = spin · lateral).
    pub(crate) fn place(&self, d: [f64; 3]) -> ([f64; 3], [f64; 3]) {
        let (s, c) = (self.sin, self.cos);
        let w = self.offset(d);
        let (spin, v) = (self.spin, self.velocity);
        let vel = [v[0] + spin * c * w[2], v[1] + spin * s * w[2], v[2] - spin * (s * w[1] + c * w[0])];
        (w, vel)
    }
}

/// The outcome of one contact evaluation.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TireForces {
    /// Contact points with the force each puts on the soil (for the terrain).
    pub contacts: Vec<ContactPoint>,
    /// Force of the soil on the spindle, N, and its moment about the spindle centre, N·m.
    pub spindle_force_n: [f64; 3],
    pub spindle_moment_nm: [f64; 3],
    /// Largest penetration into the current surface, m.
    pub max_penetration_m: f64,
    /// Bulldozing force at the rut front, N.
    pub bulldozing_n: f64,
    /// The contact's normal damping summed over the points in contact, N·s/m (before
    /// [`TractionParams::damping_scale`]).
    pub damping_n_s_m: f64,
}

/// A rigid lugged tire with the shear memory of each surface point.
#[derive(Debug, Clone)]
pub struct RigidTire {
    spec: RigidTireSpec,
    points: Vec<SurfacePoint>,
    memory: Vec<f64>,
}

impl RigidTire {
    /// Samples the surface: carcass points at `point_spacing_m`, lug tops where the chevron
    /// lugs are.
    pub fn new(spec: RigidTireSpec) -> Result<RigidTire, TireSpecError> {
        TireSpecError::check_wheel(spec.radius_m, spec.width_m, spec.point_spacing_m)?;
        let check = TireSpecError::check;
        check(
            "lug_height_m",
            spec.lug_height_m,
            spec.lug_height_m.is_finite() && (0.0..=0.3).contains(&spec.lug_height_m),
            "0 ≤ lug_height_m ≤ 0.3",
        )?;
        check("lug_width_m", spec.lug_width_m, spec.lug_width_m.is_finite() && spec.lug_width_m > 0.0, "lug_width_m > 0")?;
        check(
            "chevron_deg",
            spec.chevron_deg,
            spec.chevron_deg.is_finite() && (0.0..80.0).contains(&spec.chevron_deg),
            "0 ≤ chevron_deg < 80",
        )?;
        check("lugs", spec.lugs as f64, spec.lugs <= 200, "lugs ≤ 200")?;
        let r = spec.radius_m;
        let n_around = ((std::f64::consts::TAU * r / spec.point_spacing_m).round() as usize).max(8);
        let n_across = ((spec.width_m / spec.point_spacing_m).round() as usize).max(1);
        let d_angle = std::f64::consts::TAU / n_around as f64;
        let dy = spec.width_m / n_across as f64;
        let lug_half_angle = 0.5 * spec.lug_width_m / (r + spec.lug_height_m);
        let tan_chevron = spec.chevron_deg.to_radians().tan();
        let lug_centre = |k: u32, y: f64| std::f64::consts::TAU * k as f64 / spec.lugs.max(1) as f64 + y.abs() * tan_chevron / r;
        let wrap = |a: f64| (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
        let mut points = Vec::new();
        for b in 0..n_across {
            let y = -0.5 * spec.width_m + (b as f64 + 0.5) * dy;
            for a in 0..n_around {
                let angle = a as f64 * d_angle;
                let on_lug =
                    spec.lug_height_m > 0.0 && (0..spec.lugs).any(|k| wrap(angle - lug_centre(k, y)).abs() <= lug_half_angle);
                points.push(SurfacePoint { angle_rad: angle, y_m: y, radius_m: r, area_m2: r * d_angle * dy, lug: false });
                if on_lug {
                    points.push(SurfacePoint {
                        angle_rad: angle,
                        y_m: y,
                        radius_m: r + spec.lug_height_m,
                        area_m2: (r + spec.lug_height_m) * d_angle * dy,
                        lug: true,
                    });
                }
            }
        }
        let memory = vec![0.0; points.len()];
        Ok(RigidTire { spec, points, memory })
    }

    /// The geometry.
    pub fn spec(&self) -> &RigidTireSpec {
        &self.spec
    }

    /// Outer radius (carcass + lugs), m.
    pub fn outer_radius_m(&self) -> f64 {
        self.spec.radius_m + self.spec.lug_height_m
    }

    /// Number of surface points.
    pub fn points(&self) -> usize {
        self.points.len()
    }

    /// Contacts with the patch at `pose` over a tick of `dt_s`: the force of every point in
    /// the soil, bulldozing at the rut front, and the spindle force and moment.
    pub fn contact(&mut self, traction: &TractionParams, patch: &Patch, pose: &Pose, dt_s: f64) -> TireForces {
        let mut out = TireForces::default();
        let c = pose.centre_m;
        let frame = pose.frame();
        let (mut front_x, mut front_depth, mut front) = (f64::NEG_INFINITY, 0.0f64, [0.0; 2]);
        let mut front_road = None;
        let points = std::mem::take(&mut self.points);
        for (i, sp) in points.iter().enumerate() {
            let a = sp.angle_rad + pose.spin_angle_rad;
            // Local offset from the spindle: straight down at a = 0, rotating about +y.
            let local = [-sp.radius_m * a.sin(), sp.y_m, -sp.radius_m * a.cos()];
            if local[2] > -0.5 * sp.radius_m {
                self.memory[i] = 0.0;
                continue; // upper part of the wheel: never in the soil
            }
            let (d, vel) = frame.place(local);
            let pos = [c[0] + d[0], c[1] + d[1], c[2] + d[2]];
            let Some(road) = patch.road(pos[0], pos[1]) else {
                self.memory[i] = 0.0;
                continue;
            };
            let f = point_force(
                traction,
                &road,
                &ContactSample { position_m: pos, velocity_m_s: vel, area_m2: sp.area_m2 },
                &mut self.memory[i],
                dt_s,
            );
            if f.pressure_pa <= 0.0 {
                continue;
            }
            out.max_penetration_m = out.max_penetration_m.max(f.penetration_m);
            out.damping_n_s_m += f.damping_n_s_m;
            // The rut front: the foremost point of the wheel's front half.
            if local[0] > 0.0 && local[0] > front_x {
                front_x = local[0];
                front = [pos[0], pos[1]];
                front_road = Some(road);
            }
            if local[0] > 0.0 {
                front_depth = front_depth.max(f.penetration_m);
            }
            out.push(c, pos, f.force_on_soil_n, sp.area_m2, f.slip_velocity_m_s);
        }
        self.points = points;
        out.bulldoze(traction, pose, self.spec.width_m, front_road.map(|r| (front, r)), front_depth);
        out
    }
}

impl TireForces {
    /// Bulldozing of the rut front (Rankine passive on the tire's width, down to the front's
    /// depth) while the wheel moves: a contact at the front point, along the motion.
    pub(crate) fn bulldoze(
        &mut self,
        traction: &TractionParams,
        pose: &Pose,
        width_m: f64,
        front: Option<([f64; 2], RoadSample)>,
        front_depth: f64,
    ) {
        let v = pose.velocity_m_s;
        let speed = (v[0] * v[0] + v[1] * v[1]).sqrt();
        if let (Some((at, road)), true) = (front, speed > 1e-6 && front_depth > 0.0) {
            let fb = bulldozing_force(width_m, front_depth, traction.unit_weight_n_m3, road.cohesion_pa, road.friction_angle_rad);
            self.bulldozing_n = fb;
            let f = [fb * v[0] / speed, fb * v[1] / speed, 0.0];
            self.push(pose.centre_m, [at[0], at[1], road.height_m], f, 0.0, [0.0; 2]);
        }
    }

    /// Adds a contact and its reaction on the tire (from the f32 force the soil receives, so
    /// the spindle force is exactly minus what the terrain is given).
    pub(crate) fn push(&mut self, centre: [f64; 3], pos: [f64; 3], f_soil: [f64; 3], area: f64, slip: [f64; 2]) {
        let f32s = f_soil.map(|v| v as f32);
        self.contacts.push(ContactPoint {
            position_m: pos,
            force_n: f32s,
            area_m2: area as f32,
            slip_velocity_m_s: slip.map(|v| v as f32),
        });
        let f = f32s.map(|v| -(v as f64));
        let r = [pos[0] - centre[0], pos[1] - centre[1], pos[2] - centre[2]];
        for (acc, fk) in self.spindle_force_n.iter_mut().zip(f) {
            *acc += fk;
        }
        self.spindle_moment_nm[0] += r[1] * f[2] - r[2] * f[1];
        self.spindle_moment_nm[1] += r[2] * f[0] - r[0] * f[2];
        self.spindle_moment_nm[2] += r[0] * f[1] - r[1] * f[0];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_patch::flat;

    #[test]
    fn bad_specs_are_named() {
        for (spec, field) in [
            (RigidTireSpec { radius_m: -1.0, ..Default::default() }, "radius_m"),
            (RigidTireSpec { width_m: f64::NAN, ..Default::default() }, "width_m"),
            (RigidTireSpec { chevron_deg: 85.0, ..Default::default() }, "chevron_deg"),
            (RigidTireSpec { point_spacing_m: 0.0, ..Default::default() }, "point_spacing_m"),
        ] {
            assert_eq!(RigidTire::new(spec).unwrap_err().field, field);
        }
    }

    #[test]
    fn bad_poses_and_interface_parameters_are_named() {
        let pose = Pose { heading_rad: f64::NAN, ..Default::default() };
        assert_eq!(pose.validate().unwrap_err().field, "heading_rad");
        assert!(Pose::default().validate().is_ok());
        let p = TractionParams { damping_scale: -1.0, ..Default::default() };
        assert_eq!(p.validate().unwrap_err().field, "damping_scale");
        assert!(TractionParams::default().validate().is_ok());
    }

    #[test]
    fn lugs_cover_about_their_share_of_the_circumference() {
        let t = RigidTire::new(RigidTireSpec { point_spacing_m: 0.005, ..Default::default() }).unwrap();
        let lug = t.points.iter().filter(|p| p.lug).count() as f64;
        let carcass = t.points.iter().filter(|p| !p.lug).count() as f64;
        let expect = 16.0 * 0.03 / (std::f64::consts::TAU * 0.625);
        assert!((lug / carcass - expect).abs() < 0.25 * expect, "lug share {} vs {expect}", lug / carcass);
    }

    #[test]
    fn a_pressed_wheel_carries_its_load_and_a_spinning_one_pulls() {
        let mut t = RigidTire::new(RigidTireSpec { lug_height_m: 0.0, ..Default::default() }).unwrap();
        let patch = flat(2e6);
        let p = TractionParams::default();
        // Carcass 1 cm into a flat surface, at rest.
        let pose = Pose { centre_m: [0.0, 0.0, 0.59], ..Default::default() };
        let f = t.contact(&p, &patch, &pose, 0.05);
        assert!(f.spindle_force_n[2] > 0.0, "the soil pushes the wheel up");
        assert!(f.spindle_force_n[0].abs() < 1e-6 * f.spindle_force_n[2], "symmetric: no longitudinal force at rest");
        assert!((f.max_penetration_m - 0.01).abs() < 1e-3);
        let total_soil: f64 = f.contacts.iter().map(|c| c.force_n[2] as f64).sum();
        assert!((total_soil + f.spindle_force_n[2]).abs() < 1e-6 * f.spindle_force_n[2], "action = reaction");
        // Driven at 15 % slip: the soil pushes the tire forward (traction), the soil backward.
        let drive = |slip: f64| {
            let mut t = RigidTire::new(RigidTireSpec { lug_height_m: 0.0, ..Default::default() }).unwrap();
            let v = 0.67056;
            let pose = Pose {
                centre_m: [0.0, 0.0, 0.59],
                velocity_m_s: [v, 0.0, 0.0],
                spin_rate_rad_s: v / ((1.0 - slip) * 0.6),
                ..Default::default()
            };
            let mut fx = 0.0;
            for _ in 0..10 {
                fx = t.contact(&p, &patch, &pose, 0.05).spindle_force_n[0];
            }
            fx
        };
        let (low, high) = (drive(0.01), drive(0.15));
        assert!(high > low && high > 0.0, "traction grows with slip: {low} → {high}");
    }
}
