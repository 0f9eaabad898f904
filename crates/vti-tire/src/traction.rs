//! The tire–terrain traction model (PHYSICS.md §5), usable by any tire model: per contact point,
//! the force it puts on the soil, from the latest patch.
//!
//! - Normal pressure from the penetration into the current surface through the contact
//!   stiffness and damping the patch carries, on top of the stress the surface already
//!   carries: p = max(0, σ_s + k·δ + c·δ̇). The current surface is in equilibrium with σ_s, so a
//!   tire resting on it keeps pressing with σ_s; without σ_s the pressure would drop to zero
//!   once the soil has compacted under it, the soil would rebound, and the contact would chatter
//!   from tick to tick. A point is in contact while p > 0 (δ may be slightly negative: the
//!   elastic rebound the soil would make if the tire left).
//! - Shear from Janosi–Hanamoto on the point's accumulated shear displacement j, with the
//!   Mohr–Coulomb limit blended with rubber friction by the interlock factor of the slip
//!   velocity: τ_max = κ(c + σ tanφ) + (1 − κ)μσ, κ = 1 − e^(−ṡ/k_s), τ = τ_max(1 − e^(−j/K)).
//! - Bulldozing: Rankine passive pressure on a face of width b reaching depth z.
//! - Slip-sinkage: the shear the points put on the soil raises τ_oct, and the terrain's
//!   shear-induced compaction turns that into sinkage (vti-soil).

use vti_client::RoadSample;

/// Parameters of the interface (not of the soil, which the patch carries).
/// `#[repr(C)]`: the C API's `VtiTractionParams` (vti_tire.h) is this struct.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TractionParams {
    /// Rubber–soil friction coefficient μ of the interlock blend.
    pub rubber_friction: f64,
    /// Interlock slip-velocity scale k_s, m/s (Madsen: 0.02794 m/s = 1.1 in/s).
    pub interlock_velocity_m_s: f64,
    /// Soil unit weight γ for bulldozing, N/m³ (1250 kg/m³ · 9.81 m/s²).
    pub unit_weight_n_m3: f64,
    /// Factor on the patch's contact damping (1: as the soil gives it). A tire model that
    /// integrates its wheel explicitly with a light unsprung mass m at step dt cannot take a
    /// damping C (N·s/m, [`PointForce::damping_n_s_m`] summed) with C·dt/m ≳ 2: it overshoots
    /// every step and chatters. 1/(1 + C·dt/m) is the damping an implicit step would apply.
    pub damping_scale: f64,
}

impl Default for TractionParams {
    fn default() -> Self {
        TractionParams { rubber_friction: 0.605, interlock_velocity_m_s: 0.02794, unit_weight_n_m3: 12_262.5, damping_scale: 1.0 }
    }
}

impl TractionParams {
    /// Every parameter finite and ≥ 0; the error names the first that is not.
    pub fn validate(&self) -> Result<(), crate::rigid::TireSpecError> {
        [
            ("rubber_friction", self.rubber_friction),
            ("interlock_velocity_m_s", self.interlock_velocity_m_s),
            ("unit_weight_n_m3", self.unit_weight_n_m3),
            ("damping_scale", self.damping_scale),
        ]
        .into_iter()
        .try_for_each(|(field, v)| {
            crate::rigid::TireSpecError::check(field, v, v.is_finite() && v >= 0.0, "must be finite and ≥ 0")
        })
    }
}

/// Mohr–Coulomb shear strength τ_max = c + σ tanφ (Pa).
#[inline]
pub fn mohr_coulomb(cohesion_pa: f64, sigma_pa: f64, friction_angle_rad: f64) -> f64 {
    cohesion_pa + sigma_pa * friction_angle_rad.tan()
}

/// Janosi–Hanamoto: the fraction τ/τ_max = 1 − e^(−j/K) mobilised at shear displacement j.
#[inline]
pub fn janosi_fraction(j_m: f64, k_m: f64) -> f64 {
    1.0 - (-j_m.abs() / k_m).exp()
}

/// Interlock factor κ = 1 − e^(−ṡ/k_s) of slip velocity ṡ.
#[inline]
pub fn interlock(slip_speed_m_s: f64, ks_m_s: f64) -> f64 {
    1.0 - (-slip_speed_m_s.abs() / ks_m_s).exp()
}

/// The blended limit τ_max = κ(c + σ tanφ) + (1 − κ) μ σ (Pa).
#[inline]
pub fn blended_limit(kappa: f64, cohesion_pa: f64, sigma_pa: f64, friction_angle_rad: f64, mu: f64) -> f64 {
    kappa * mohr_coulomb(cohesion_pa, sigma_pa, friction_angle_rad) + (1.0 - kappa) * mu * sigma_pa
}

/// Rigid-wheel shear displacement j(θ) = r[(θ1 − θ) − (1 − i)(sin θ1 − sin θ)] at angle θ of a
/// wheel of radius r with entry angle θ1 and slip i.
#[inline]
pub fn rigid_wheel_shear_displacement(radius_m: f64, theta1_rad: f64, theta_rad: f64, slip: f64) -> f64 {
    radius_m * ((theta1_rad - theta_rad) - (1.0 - slip) * (theta1_rad.sin() - theta_rad.sin()))
}

/// Longitudinal slip i = 1 − v/(ω r) (driving; 0 for a free-rolling wheel, 1 for spinning on
/// the spot). For ω r = 0 the slip is 0 when v = 0, else −1 (locked, skidding).
#[inline]
pub fn slip(v_m_s: f64, omega_rad_s: f64, radius_m: f64) -> f64 {
    let wr = omega_rad_s * radius_m;
    if wr.abs() < 1e-12 {
        if v_m_s.abs() < 1e-12 {
            0.0
        } else {
            -1.0
        }
    } else {
        1.0 - v_m_s / wr
    }
}

/// Rankine passive coefficient N_φ = tan²(45° + φ/2).
#[inline]
pub fn passive_coefficient(friction_angle_rad: f64) -> f64 {
    (std::f64::consts::FRAC_PI_4 + 0.5 * friction_angle_rad).tan().powi(2)
}

/// Bulldozing force on a face of width b reaching depth z (Rankine passive pressure), N:
/// F_b = b(½ γ z² N_φ + 2 c z √N_φ).
#[inline]
pub fn bulldozing_force(width_m: f64, depth_m: f64, unit_weight_n_m3: f64, cohesion_pa: f64, friction_angle_rad: f64) -> f64 {
    if depth_m <= 0.0 {
        return 0.0;
    }
    let n = passive_coefficient(friction_angle_rad);
    width_m * (0.5 * unit_weight_n_m3 * depth_m * depth_m * n + 2.0 * cohesion_pa * depth_m * n.sqrt())
}

/// One point of a tire surface against the soil.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactSample {
    /// World position, m.
    pub position_m: [f64; 3],
    /// Velocity of the tire surface at the point, m/s (the soil is at rest).
    pub velocity_m_s: [f64; 3],
    /// Area the point stands for, m².
    pub area_m2: f64,
}

/// What the model found at a point.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PointForce {
    /// Force the tire puts on the soil, N (world frame).
    pub force_on_soil_n: [f64; 3],
    /// Penetration into the current surface, m (0 when not in contact).
    pub penetration_m: f64,
    /// Normal pressure and shear stress, Pa.
    pub pressure_pa: f64,
    pub shear_pa: f64,
    /// Slip velocity of the tire surface over the soil (horizontal), m/s.
    pub slip_velocity_m_s: [f64; 2],
    /// The point's normal contact damping, N·s/m (the patch's, times the area; before
    /// `damping_scale`): what the tire's integrator must be able to take.
    pub damping_n_s_m: f64,
}

/// The force of one point from the road under it. `shear_displacement_m` is the point's
/// accumulated Janosi j (its memory; the caller keeps it per point, resets it when the point
/// leaves the soil); it is advanced by |slip| · dt here.
pub fn point_force(
    p: &TractionParams,
    road: &RoadSample,
    s: &ContactSample,
    shear_displacement_m: &mut f64,
    dt_s: f64,
) -> PointForce {
    let penetration = road.height_m - s.position_m[2];
    // Above the surface by more than the elastic rebound σ_s/k: not in contact.
    if road.surface_stress_pa + road.stiffness_pa_m * penetration <= 0.0 {
        *shear_displacement_m = 0.0;
        return PointForce::default();
    }
    // Surface normal from the slopes; δ̇ is the velocity into the soil along it.
    let nrm = {
        let (a, b) = (-road.dzdx, -road.dzdy);
        let l = (a * a + b * b + 1.0).sqrt();
        [a / l, b / l, 1.0 / l]
    };
    let v = s.velocity_m_s;
    let v_n = v[0] * nrm[0] + v[1] * nrm[1] + v[2] * nrm[2];
    let pressure =
        (road.surface_stress_pa + road.stiffness_pa_m * penetration - p.damping_scale * road.damping_pa_s_m * v_n).max(0.0);
    if pressure <= 0.0 {
        *shear_displacement_m = 0.0;
        return PointForce::default();
    }
    // Tangential slip velocity (surface velocity minus its normal part).
    let vt = [v[0] - v_n * nrm[0], v[1] - v_n * nrm[1], v[2] - v_n * nrm[2]];
    let speed = (vt[0] * vt[0] + vt[1] * vt[1] + vt[2] * vt[2]).sqrt();
    *shear_displacement_m += speed * dt_s;
    let kappa = interlock(speed, p.interlock_velocity_m_s);
    let limit = blended_limit(kappa, road.cohesion_pa, pressure, road.friction_angle_rad, p.rubber_friction);
    let tau = limit * janosi_fraction(*shear_displacement_m, road.shear_modulus_k_m);
    let n_force = pressure * s.area_m2;
    let t_force = tau * s.area_m2;
    // The soil is pushed into (−normal) and dragged along the surface's slip direction.
    let dir = if speed > 1e-12 { [vt[0] / speed, vt[1] / speed, vt[2] / speed] } else { [0.0; 3] };
    let mut f = [0, 1, 2].map(|k| -n_force * nrm[k] + t_force * dir[k]);
    // The soil takes pressing loads only (docs/PROTOCOL.md: a contact whose F_z pulls the soil
    // up is refused): on a slope the shear along a rising slip direction can outweigh the normal
    // pressure's vertical part; the vertical pull is dropped, not sent.
    f[2] = f[2].min(0.0);
    PointForce {
        force_on_soil_n: f,
        penetration_m: penetration,
        pressure_pa: pressure,
        shear_pa: tau,
        slip_velocity_m_s: [vt[0], vt[1]],
        damping_n_s_m: road.damping_pa_s_m * s.area_m2,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::{assert_abs_diff_eq, assert_relative_eq};

    fn road(k: f64) -> RoadSample {
        RoadSample {
            height_m: 0.0,
            dzdx: 0.0,
            dzdy: 0.0,
            stiffness_pa_m: k,
            damping_pa_s_m: 0.0,
            cohesion_pa: 13.79e3,
            friction_angle_rad: 11f64.to_radians(),
            shear_modulus_k_m: 0.006,
            uscs: 10,
            surface_stress_pa: 0.0,
        }
    }

    #[test]
    fn reference_values_of_physics_5() {
        // j/K = 1 → τ/τmax = 0.632121.
        assert_abs_diff_eq!(janosi_fraction(0.006, 0.006), 0.632121, epsilon = 5e-7);
        // Bulldozing: b = 0.3 m, z = 0.05 m, γ = 12.2625 kN/m³, c = 13.79 kPa, φ = 11°.
        let phi = 11f64.to_radians();
        assert_abs_diff_eq!(passive_coefficient(phi), 1.471604, epsilon = 5e-7);
        assert_abs_diff_eq!(bulldozing_force(0.3, 0.05, 12_262.5, 13_790.0, phi) / 1e3, 0.508625, epsilon = 5e-7);
        // Mohr–Coulomb and the interlock blend: κ = 1 − e^(−1) at ṡ = k_s.
        assert_relative_eq!(mohr_coulomb(10e3, 50e3, 30f64.to_radians()), 10e3 + 50e3 / 3f64.sqrt(), max_relative = 1e-12);
        let kappa = interlock(0.02794, 0.02794);
        assert_relative_eq!(kappa, 1.0 - (-1.0f64).exp(), max_relative = 1e-12);
        let blend = blended_limit(kappa, 12.9e3, 100e3, 28f64.to_radians(), 0.605);
        assert_relative_eq!(
            blend,
            kappa * (12.9e3 + 100e3 * 28f64.to_radians().tan()) + (1.0 - kappa) * 60.5e3,
            max_relative = 1e-12
        );
        assert_eq!(blended_limit(0.0, 12.9e3, 100e3, 0.5, 0.605), 60.5e3);
    }

    #[test]
    fn rigid_wheel_shear_displacement_and_slip() {
        // At entry j = 0; with i = 0 at θ = 0: r[θ1 − sin θ1]; with i = 1: r θ1.
        assert_eq!(rigid_wheel_shear_displacement(0.5, 0.4, 0.4, 0.2), 0.0);
        assert_relative_eq!(rigid_wheel_shear_displacement(0.5, 0.4, 0.0, 0.0), 0.5 * (0.4 - 0.4f64.sin()), max_relative = 1e-12);
        assert_relative_eq!(rigid_wheel_shear_displacement(0.5, 0.4, 0.0, 1.0), 0.2, max_relative = 1e-12);
        assert_relative_eq!(slip(0.85, 2.0, 0.5), 0.15, max_relative = 1e-12);
        assert_eq!(slip(0.0, 0.0, 0.5), 0.0);
        assert_eq!(slip(1.0, 0.0, 0.5), -1.0);
    }

    #[test]
    fn on_a_steep_slope_the_shear_never_lifts_the_soil() {
        // 60° slope rising along +x, the surface sliding up it: the shear's vertical part would
        // outweigh the pressure's; the point presses (F_z ≤ 0) and keeps its horizontal drag.
        let r = RoadSample { dzdx: 3f64.sqrt(), ..road(2e6) };
        let s = ContactSample { position_m: [0.0, 0.0, -0.001], velocity_m_s: [1.0, 0.0, 3f64.sqrt()], area_m2: 1e-3 };
        let mut j = 0.05;
        let f = point_force(&TractionParams::default(), &r, &s, &mut j, 0.01);
        assert!(f.pressure_pa > 0.0 && f.shear_pa > 0.5 * f.pressure_pa);
        assert_eq!(f.force_on_soil_n[2], 0.0, "{f:?}");
        assert!(f.force_on_soil_n[0] > 0.0);
    }

    #[test]
    fn point_force_pushes_down_and_drags_along_the_slip() {
        let p = TractionParams::default();
        let r = road(1e6);
        let mut j = 0.0;
        let s = ContactSample { position_m: [0.0, 0.0, -0.01], velocity_m_s: [0.1, 0.0, 0.0], area_m2: 1e-3 };
        let f = point_force(&p, &r, &s, &mut j, 0.05);
        assert_relative_eq!(f.pressure_pa, 1e4, max_relative = 1e-12);
        assert_relative_eq!(f.force_on_soil_n[2], -10.0, max_relative = 1e-12);
        assert!(f.force_on_soil_n[0] > 0.0, "the soil is dragged along the slip");
        assert_relative_eq!(j, 0.005, max_relative = 1e-12);
        // Shear grows with accumulated displacement toward its limit.
        let f2 = point_force(&p, &r, &s, &mut j, 0.05);
        assert!(f2.shear_pa > f.shear_pa);
        // Out of the soil: no force and the memory resets.
        let up = ContactSample { position_m: [0.0, 0.0, 0.01], ..s };
        assert_eq!(point_force(&p, &r, &up, &mut j, 0.05), PointForce::default());
        assert_eq!(j, 0.0);
    }

    #[test]
    fn a_surface_carrying_stress_keeps_pushing_back_until_the_elastic_rebound_is_used_up() {
        let p = TractionParams::default();
        let r = RoadSample { surface_stress_pa: 50e3, ..road(1e6) };
        let at = |z: f64| {
            let mut j = 0.0;
            point_force(&p, &r, &ContactSample { position_m: [0.0, 0.0, z], velocity_m_s: [0.0; 3], area_m2: 1e-3 }, &mut j, 0.05)
                .pressure_pa
        };
        assert_relative_eq!(at(0.0), 50e3, max_relative = 1e-12);
        assert_relative_eq!(at(-0.01), 60e3, max_relative = 1e-12);
        assert_relative_eq!(at(0.02), 30e3, max_relative = 1e-12);
        assert_eq!(at(0.06), 0.0, "beyond σ_s/k = 5 cm above the surface: no contact");
    }

    #[test]
    fn faster_slip_mobilises_more_interlock_and_more_shear() {
        let p = TractionParams::default();
        let r = road(1e6);
        let shear = |v: f64| {
            let mut j = 0.05; // well past K: fully mobilised
            point_force(
                &p,
                &r,
                &ContactSample { position_m: [0.0, 0.0, -0.02], velocity_m_s: [v, 0.0, 0.0], area_m2: 1e-3 },
                &mut j,
                0.0,
            )
            .shear_pa
        };
        assert!(shear(0.2) > shear(0.01));
        // Damping resists penetration speed.
        let mut j = 0.0;
        let damped = RoadSample { damping_pa_s_m: 1e5, ..r };
        let into = point_force(
            &p,
            &damped,
            &ContactSample { position_m: [0.0, 0.0, -0.01], velocity_m_s: [0.0, 0.0, -0.1], area_m2: 1e-3 },
            &mut j,
            0.05,
        );
        assert_relative_eq!(into.pressure_pa, 1e4 + 1e4, max_relative = 1e-12);
    }
}
