//! A flexible tire: a rigid rim inside a tread ring on a radial spring–damper bed (the radial
//! spring model of tire mechanics, one spring per surface point). Each point of the tread sits
//! at the undeflected radius until the soil pushes it in; there its radial deflection δ balances
//! the bed against the soil, the footprint flattens, and the load spreads over a longer patch
//! with less sinkage than a rigid wheel's when the bed is soft against the soil.
//!
//! Per point, with the soil's pressure p_s = σ_s + k_s·(pen₀ − δ·cos a) for the penetration pen₀
//! of the undeflected point (a: the point's angle from straight down) and the bed's
//! p_t = k_t·δ + c_t·(δ − δ_prev)/dt along the radius, the radial balance p_s·cos a = p_t gives
//! δ = ((σ_s + k_s·pen₀)·cos a + c_t·δ_prev/dt) / (k_t + c_t/dt + k_s·cos²a), clamped to
//! [0, max_deflection]: implicit in δ, so it is stable at any time step. The deflected point then
//! meets the traction model like any other ([`crate::traction::point_force`]).

use crate::rigid::{Pose, TireForces, TireSpecError};
use crate::traction::{point_force, ContactSample, TractionParams};
use serde::{Deserialize, Serialize};
use vti_client::Patch;

/// Geometry and tread bed of the flexible tire.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FlexTireSpec {
    /// Undeflected outer radius, m.
    pub radius_m: f64,
    /// Width, m.
    pub width_m: f64,
    /// Radial stiffness of the tread bed, Pa/m (pressure per metre of deflection; a car tire at
    /// about 2 bar with a 0.15 m × 0.2 m footprint and 20 mm deflection: ≈ 1e7).
    pub radial_stiffness_pa_m: f64,
    /// Radial damping of the bed, Pa·s/m.
    pub radial_damping_pa_s_m: f64,
    /// Deflection limit (the rim), m.
    pub max_deflection_m: f64,
    /// Spacing of the surface points, m.
    pub point_spacing_m: f64,
}

impl Default for FlexTireSpec {
    fn default() -> Self {
        FlexTireSpec {
            radius_m: 0.6,
            width_m: 0.3,
            radial_stiffness_pa_m: 1e7,
            radial_damping_pa_s_m: 1e4,
            max_deflection_m: 0.1,
            point_spacing_m: 0.0254,
        }
    }
}

/// A flexible tire with each surface point's deflection and Janosi memory.
#[derive(Debug, Clone)]
pub struct FlexTire {
    spec: FlexTireSpec,
    /// (angle, lateral offset, area) of each point.
    points: Vec<(f64, f64, f64)>,
    deflection: Vec<f64>,
    memory: Vec<f64>,
    contact_length_m: f64,
}

impl FlexTire {
    /// Samples the tread at `point_spacing_m` around and across.
    pub fn new(spec: FlexTireSpec) -> Result<FlexTire, TireSpecError> {
        TireSpecError::check_wheel(spec.radius_m, spec.width_m, spec.point_spacing_m)?;
        let check = TireSpecError::check;
        let r = spec.radius_m;
        let k = spec.radial_stiffness_pa_m;
        check("radial_stiffness_pa_m", k, k.is_finite() && (1e3..=1e12).contains(&k), "1e3 ≤ radial_stiffness_pa_m ≤ 1e12")?;
        let c = spec.radial_damping_pa_s_m;
        check("radial_damping_pa_s_m", c, c.is_finite() && (0.0..=1e9).contains(&c), "0 ≤ radial_damping_pa_s_m ≤ 1e9")?;
        let m = spec.max_deflection_m;
        check("max_deflection_m", m, m.is_finite() && m >= 0.0 && m < 0.5 * r, "0 ≤ max_deflection_m < radius_m / 2")?;
        let s = spec.point_spacing_m;
        let n_around = ((std::f64::consts::TAU * r / s).round() as usize).max(8);
        let n_across = ((spec.width_m / s).round() as usize).max(1);
        let (da, dy) = (std::f64::consts::TAU / n_around as f64, spec.width_m / n_across as f64);
        let points: Vec<_> = (0..n_across)
            .flat_map(|b| {
                let y = -0.5 * spec.width_m + (b as f64 + 0.5) * dy;
                (0..n_around).map(move |a| (a as f64 * da, y, r * da * dy))
            })
            .collect();
        let n = points.len();
        Ok(FlexTire { spec, points, deflection: vec![0.0; n], memory: vec![0.0; n], contact_length_m: 0.0 })
    }

    /// The geometry and bed.
    pub fn spec(&self) -> &FlexTireSpec {
        &self.spec
    }

    /// Number of surface points.
    pub fn points(&self) -> usize {
        self.points.len()
    }

    /// Largest deflection after the last contact, m.
    pub fn max_deflection_m(&self) -> f64 {
        self.deflection.iter().fold(0.0, |a, &b| a.max(b))
    }

    /// Length along the heading over which points touched the soil in the last contact, m.
    pub fn contact_length_m(&self) -> f64 {
        self.contact_length_m
    }

    /// Contacts with the patch at `pose` over a tick of `dt_s`: each point deflects until the
    /// bed balances the soil, then the traction model gives its force; bulldozing at the front.
    pub fn contact(&mut self, traction: &TractionParams, patch: &Patch, pose: &Pose, dt_s: f64) -> TireForces {
        let mut out = TireForces::default();
        let sp = self.spec;
        let c = pose.centre_m;
        let frame = pose.frame();
        let (mut front_x, mut front_depth, mut front) = (f64::NEG_INFINITY, 0.0f64, None);
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for (i, &(angle, y, area)) in self.points.iter().enumerate() {
            let a = angle + pose.spin_angle_rad;
            let cos_a = a.cos();
            let unit = [-a.sin(), 0.0, -cos_a];
            if cos_a < 0.5 {
                // Upper part: never in the soil; the tread springs back.
                self.deflection[i] = 0.0;
                self.memory[i] = 0.0;
                continue;
            }
            let undeflected = frame.offset([sp.radius_m * unit[0], y, sp.radius_m * unit[2]]);
            let Some(road) = patch.road(c[0] + undeflected[0], c[1] + undeflected[1]) else {
                self.deflection[i] = 0.0;
                self.memory[i] = 0.0;
                continue;
            };
            let pen0 = road.height_m - (c[2] + undeflected[2]);
            let (k_s, k_t, c_t) = (road.stiffness_pa_m, sp.radial_stiffness_pa_m, sp.radial_damping_pa_s_m);
            let drive = (road.surface_stress_pa + k_s * pen0) * cos_a;
            let delta = if drive > 0.0 {
                ((drive + c_t * self.deflection[i] / dt_s) / (k_t + c_t / dt_s + k_s * cos_a * cos_a))
                    .clamp(0.0, sp.max_deflection_m)
            } else {
                0.0
            };
            self.deflection[i] = delta;
            let r = sp.radius_m - delta;
            let local = [r * unit[0], y, r * unit[2]];
            let (d, vel) = frame.place(local);
            let pos = [c[0] + d[0], c[1] + d[1], c[2] + d[2]];
            let f = point_force(
                traction,
                &road,
                &ContactSample { position_m: pos, velocity_m_s: vel, area_m2: area },
                &mut self.memory[i],
                dt_s,
            );
            if f.pressure_pa <= 0.0 {
                continue;
            }
            out.max_penetration_m = out.max_penetration_m.max(f.penetration_m);
            out.damping_n_s_m += f.damping_n_s_m;
            lo = lo.min(local[0]);
            hi = hi.max(local[0]);
            if local[0] > 0.0 {
                front_depth = front_depth.max(f.penetration_m);
                if local[0] > front_x {
                    front_x = local[0];
                    front = Some(([pos[0], pos[1]], road));
                }
            }
            out.push(c, pos, f.force_on_soil_n, area, f.slip_velocity_m_s);
        }
        self.contact_length_m = if hi >= lo { hi - lo } else { 0.0 };
        out.bulldoze(traction, pose, sp.width_m, front, front_depth);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rigid::{RigidTire, RigidTireSpec};
    use crate::test_patch::flat;

    /// The spindle height at which a tire at rest carries `load_n` on `patch` (bisection; the
    /// tire's state is reset between tries), and the forces there.
    fn carry(contact: &mut dyn FnMut(f64) -> TireForces, load_n: f64, radius: f64) -> (f64, TireForces) {
        let (mut lo, mut hi) = (radius - 0.2, radius + 0.01);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if contact(mid).spindle_force_n[2] > load_n {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let z = 0.5 * (lo + hi);
        (z, contact(z))
    }

    fn at(z: f64) -> Pose {
        Pose { centre_m: [0.0, 0.0, z], ..Default::default() }
    }

    fn spread(f: &TireForces) -> f64 {
        let xs = f.contacts.iter().map(|c| c.position_m[0]);
        xs.clone().fold(f64::NEG_INFINITY, f64::max) - xs.fold(f64::INFINITY, f64::min)
    }

    #[test]
    fn bad_specs_are_named() {
        for (spec, field) in [
            (FlexTireSpec { radial_stiffness_pa_m: 0.0, ..Default::default() }, "radial_stiffness_pa_m"),
            (FlexTireSpec { radial_damping_pa_s_m: f64::NAN, ..Default::default() }, "radial_damping_pa_s_m"),
            (FlexTireSpec { max_deflection_m: 0.4, ..Default::default() }, "max_deflection_m"),
            (FlexTireSpec { radius_m: 5.0, ..Default::default() }, "radius_m"),
        ] {
            assert_eq!(FlexTire::new(spec).unwrap_err().field, field);
        }
    }

    #[test]
    fn the_bottom_point_balances_bed_and_soil() {
        // At the bottom (cos a = 1) without damping: δ = k_s·pen₀ / (k_t + k_s), and the soil's
        // pressure at the deflected point equals the bed's k_t·δ.
        let (k_s, k_t) = (2e6, 1e6);
        let spec = FlexTireSpec { radial_stiffness_pa_m: k_t, radial_damping_pa_s_m: 0.0, ..Default::default() };
        let mut t = FlexTire::new(spec).unwrap();
        let pen0 = 0.03;
        let f = t.contact(&TractionParams::default(), &flat(k_s as f32), &at(0.6 - pen0), 0.01);
        let delta = t.max_deflection_m();
        assert!((delta - k_s * pen0 / (k_t + k_s)).abs() < 1e-12, "δ = {delta}");
        let bottom = f.contacts.iter().map(|c| -c.force_n[2] as f64 / c.area_m2 as f64).fold(0.0, f64::max);
        assert!((bottom - k_t * delta).abs() < 1e-4 * k_t * delta, "soil {bottom} Pa vs bed {} Pa", k_t * delta);
    }

    #[test]
    fn a_soft_tire_has_a_longer_patch_and_less_sinkage_than_a_rigid_one_and_a_stiff_one_is_rigid() {
        let (k_s, load) = (2e6f32, 8000.0);
        let patch = flat(k_s);
        let p = TractionParams::default();
        let rigid_spec = RigidTireSpec { lug_height_m: 0.0, ..Default::default() };
        let mut rigid = RigidTire::new(rigid_spec).unwrap();
        let (_, fr) = carry(&mut |z| rigid.contact(&p, &patch, &at(z), 0.05), load, 0.6);
        let flex_with = |k_t: f64| {
            let spec = FlexTireSpec { radial_stiffness_pa_m: k_t, radial_damping_pa_s_m: 0.0, ..Default::default() };
            let mut t = FlexTire::new(spec).unwrap();
            let (_, f) = carry(&mut |z| t.contact(&p, &patch, &at(z), 0.05), load, 0.6);
            (f, t.contact_length_m())
        };
        assert!((fr.spindle_force_n[2] - load).abs() < 1e-3 * load, "carries the load: {}", fr.spindle_force_n[2]);
        // A bed half as stiff as the soil: the tread flattens.
        let (soft, soft_len) = flex_with(0.5 * k_s as f64);
        assert!((soft.spindle_force_n[2] - load).abs() < 1e-3 * load);
        assert!(soft_len > 1.2 * spread(&fr), "contact length: flexible {soft_len} m vs rigid {} m", spread(&fr));
        assert!(
            soft.max_penetration_m < 0.8 * fr.max_penetration_m,
            "sinkage: flexible {} m vs rigid {} m",
            soft.max_penetration_m,
            fr.max_penetration_m
        );
        // A bed 10⁵ × the soil's stiffness is the rigid smooth wheel (same points, same soil).
        let (stiff, _) = flex_with(2e11);
        let rel = (stiff.max_penetration_m - fr.max_penetration_m).abs() / fr.max_penetration_m;
        assert!(rel < 0.01, "stiff flexible {} m vs rigid {} m", stiff.max_penetration_m, fr.max_penetration_m);
    }

    #[test]
    fn the_force_turns_with_the_heading() {
        // Driven at 10 % slip along x, then the same along y (heading 90°): the same force,
        // turned by 90°.
        let patch = flat(2e6);
        let p = TractionParams::default();
        let drive = |heading: f64| {
            let mut t = FlexTire::new(FlexTireSpec { radial_stiffness_pa_m: 1e6, ..Default::default() }).unwrap();
            let v = 0.5;
            let (s, c) = heading.sin_cos();
            let pose = Pose {
                centre_m: [0.0, 0.0, 0.57],
                velocity_m_s: [v * c, v * s, 0.0],
                spin_rate_rad_s: v / (0.9 * 0.6),
                heading_rad: heading,
                ..Default::default()
            };
            let mut f = TireForces::default();
            for _ in 0..10 {
                f = t.contact(&p, &patch, &pose, 0.05);
            }
            f.spindle_force_n
        };
        let (a, b) = (drive(0.0), drive(std::f64::consts::FRAC_PI_2));
        assert!(a[0] > 100.0, "the soil pushes the driven wheel forward: {a:?}");
        let tol = 1e-3 * a[2];
        assert!((b[1] - a[0]).abs() < tol && (b[0] + a[1]).abs() < tol && (b[2] - a[2]).abs() < tol, "{a:?} vs {b:?}");
    }
}
