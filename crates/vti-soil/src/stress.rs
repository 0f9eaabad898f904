//! Point-load stress kernels (PHYSICS.md §2.1–§2.2) and stress invariants.
//!
//! Frame: `dx`, `dy` are the horizontal offsets of the field point from the load, `z` is the depth
//! of the field point below the loaded surface (positive down). Compressive stress is positive.

use std::f64::consts::PI;

/// A symmetric stress tensor in Pa, components in the order xx, yy, zz, xy, xz, yz.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Stress {
    pub xx: f64,
    pub yy: f64,
    pub zz: f64,
    pub xy: f64,
    pub xz: f64,
    pub yz: f64,
}

impl Stress {
    /// The tensor `s · n nᵀ` of a uniaxial stress `s` along the unit vector `n`.
    #[inline]
    pub fn uniaxial(s: f64, n: [f64; 3]) -> Self {
        Stress {
            xx: s * n[0] * n[0],
            yy: s * n[1] * n[1],
            zz: s * n[2] * n[2],
            xy: s * n[0] * n[1],
            xz: s * n[0] * n[2],
            yz: s * n[1] * n[2],
        }
    }

    /// Components as an array in the order xx, yy, zz, xy, xz, yz.
    #[inline]
    pub fn to_array(self) -> [f64; 6] {
        [self.xx, self.yy, self.zz, self.xy, self.xz, self.yz]
    }

    /// Inverse of [`Stress::to_array`].
    #[inline]
    pub fn from_array(a: [f64; 6]) -> Self {
        Stress { xx: a[0], yy: a[1], zz: a[2], xy: a[3], xz: a[4], yz: a[5] }
    }

    /// `self + k · other`.
    #[inline]
    pub fn add_scaled(self, k: f64, o: Stress) -> Self {
        Stress {
            xx: self.xx + k * o.xx,
            yy: self.yy + k * o.yy,
            zz: self.zz + k * o.zz,
            xy: self.xy + k * o.xy,
            xz: self.xz + k * o.xz,
            yz: self.yz + k * o.yz,
        }
    }

    /// Mean normal stress p = tr σ / 3 (Pa).
    #[inline]
    pub fn mean(&self) -> f64 {
        (self.xx + self.yy + self.zz) / 3.0
    }

    /// Von Mises deviator stress q = √(½[(σ1−σ2)² + (σ2−σ3)² + (σ3−σ1)²]) (Pa), written with
    /// the tensor components so no eigen-decomposition is needed.
    #[inline]
    pub fn deviator_q(&self) -> f64 {
        let d = (self.xx - self.yy).powi(2) + (self.yy - self.zz).powi(2) + (self.zz - self.xx).powi(2);
        let s = self.xy * self.xy + self.xz * self.xz + self.yz * self.yz;
        (0.5 * d + 3.0 * s).max(0.0).sqrt()
    }

    /// Octahedral shear stress τ_oct = (√2/3) q (Pa).
    #[inline]
    pub fn octahedral_shear(&self) -> f64 {
        std::f64::consts::SQRT_2 / 3.0 * self.deviator_q()
    }
}

/// Fröhlich-concentrated normal point load `p_n` (N, pressing into the soil) for any ν ≥ 2:
/// the full tensor of the uniaxial radial stress σ_R = ν P cos^(ν−2)θ / (2π R²) along the ray
/// from the load. ν = 3 is Boussinesq for Poisson's ratio 0.5. Returns zero at R = 0.
#[inline]
pub fn frohlich_normal(nu: f64, p_n: f64, dx: f64, dy: f64, z: f64) -> Stress {
    debug_assert!(nu >= 2.0, "Fröhlich ν must be ≥ 2, got {nu}");
    let r2 = dx * dx + dy * dy + z * z;
    if r2 <= 0.0 {
        return Stress::default();
    }
    let r = r2.sqrt();
    let cos_t = (z / r).max(0.0);
    let sigma_r = nu * p_n * cos_t.powf(nu - 2.0) / (2.0 * PI * r2);
    Stress::uniaxial(sigma_r, [dx / r, dy / r, z / r])
}

/// σ_z of the Fröhlich normal point load: ν P z^ν / (2π R^(ν+2)).
#[inline]
pub fn frohlich_sigma_z(nu: f64, p_n: f64, dx: f64, dy: f64, z: f64) -> f64 {
    let r2 = dx * dx + dy * dy + z * z;
    if r2 <= 0.0 {
        return 0.0;
    }
    nu * p_n * z.powf(nu) / (2.0 * PI * r2.powf(0.5 * (nu + 2.0)))
}

/// Boussinesq's elastic σ_z of a normal point load, 3 P z³ / (2π R⁵), written independently of
/// the Fröhlich kernel so tests can compare the two at ν = 3.
#[inline]
pub fn boussinesq_sigma_z(p_n: f64, dx: f64, dy: f64, z: f64) -> f64 {
    let r2 = dx * dx + dy * dy + z * z;
    3.0 * p_n * z * z * z / (2.0 * PI * r2 * r2 * r2.sqrt())
}

/// The exact (elastic) Cerruti components of a tangential point load `q_x` along +x that do
/// not depend on Poisson's ratio: (σ_z, τ_xz, τ_yz) in Pa.
#[inline]
pub fn cerruti_exact(q_x: f64, dx: f64, dy: f64, z: f64) -> (f64, f64, f64) {
    let r2 = dx * dx + dy * dy + z * z;
    let r5 = r2 * r2 * r2.sqrt();
    let k = 3.0 * q_x / (2.0 * PI * r5);
    (k * dx * z * z, k * dx * dx * z, k * dx * dy * z)
}

/// Fröhlich-type tangential point load `q_x` along +x (PHYSICS.md §2.2, a project choice):
/// σ_R = ν Q |cosα|^(ν−2) sign(cosα) / (2π R²) with cosα = dx/R, uniaxial along the ray. In
/// equilibrium for every ν and equal to Cerruti (Poisson 0.5) at ν = 3. Compressive ahead of
/// the load (dx > 0), tensile behind it. A tangential load in another direction is superposed
/// from its x and y components (see [`frohlich_tangential_y`]), which keeps the kernel linear.
#[inline]
pub fn frohlich_tangential_x(nu: f64, q_x: f64, dx: f64, dy: f64, z: f64) -> Stress {
    let r2 = dx * dx + dy * dy + z * z;
    if r2 <= 0.0 {
        return Stress::default();
    }
    let r = r2.sqrt();
    let cos_a = dx / r;
    let sigma_r = nu * q_x * cos_a.abs().powf(nu - 2.0) * cos_a.signum() / (2.0 * PI * r2);
    if cos_a == 0.0 {
        return Stress::default();
    }
    Stress::uniaxial(sigma_r, [dx / r, dy / r, z / r])
}

/// The Fröhlich-type tangential kernel for a load `q_y` along +y: the x kernel with the
/// horizontal axes exchanged.
#[inline]
pub fn frohlich_tangential_y(nu: f64, q_y: f64, dx: f64, dy: f64, z: f64) -> Stress {
    transpose_xy(frohlich_tangential_x(nu, q_y, dy, dx, z))
}

/// Exchanges the x and y axes of a tensor.
#[inline]
pub fn transpose_xy(s: Stress) -> Stress {
    Stress { xx: s.yy, yy: s.xx, zz: s.zz, xy: s.xy, xz: s.yz, yz: s.xz }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::quadrature::GaussLegendre;
    use approx::{assert_abs_diff_eq, assert_relative_eq};

    #[test]
    fn point_load_table_of_physics_2_1() {
        // P = 10 kN, σ_z in kPa at (r, z).
        let cases = [
            (3.0, [53.051648, 21.156644, 17.314822]),
            (4.0, [70.735530, 23.471189, 22.638106]),
            (6.0, [106.103295, 24.373927, 32.651115]),
        ];
        let points = [(0.0, 0.3), (0.2, 0.3), (0.1, 0.5)];
        for (nu, expect) in cases {
            for ((r, z), e) in points.iter().zip(expect) {
                let s = frohlich_sigma_z(nu, 10e3, *r, 0.0, *z) / 1e3;
                assert_abs_diff_eq!(s, e, epsilon = 5e-7);
                let t = frohlich_normal(nu, 10e3, *r, 0.0, *z).zz / 1e3;
                assert_abs_diff_eq!(t, e, epsilon = 5e-7);
            }
        }
    }

    #[test]
    fn worked_tensor_of_physics_2_1() {
        let s = frohlich_normal(4.0, 10e3, 0.1, 0.05, 0.3);
        let expect = [5320.4827, 1330.1207, 47884.3444, 2660.2414, 15961.4481, 7980.7241];
        // The reference gives 4 decimals.
        for (got, e) in s.to_array().iter().zip(expect) {
            assert_abs_diff_eq!(*got, e, epsilon = 5e-5);
        }
        assert_abs_diff_eq!(s.mean(), 18178.3159, epsilon = 5e-5);
        // Trace of a uniaxial tensor is σ_R.
        assert_abs_diff_eq!(3.0 * s.mean(), 54534.9478, epsilon = 1.5e-4);
    }

    #[test]
    fn nu3_equals_boussinesq() {
        for &(dx, dy, z) in &[(0.0, 0.0, 0.1), (0.3, -0.2, 0.05), (1.0, 2.0, 0.7), (-0.01, 0.02, 0.5)] {
            let f = frohlich_sigma_z(3.0, 1234.0, dx, dy, z);
            let b = boussinesq_sigma_z(1234.0, dx, dy, z);
            assert_relative_eq!(f, b, max_relative = 1e-12);
            assert_relative_eq!(frohlich_normal(3.0, 1234.0, dx, dy, z).zz, b, max_relative = 1e-12);
        }
    }

    #[test]
    fn cerruti_check_values_of_physics_2_2() {
        let (sz, _, _) = cerruti_exact(1e3, 0.1, 0.0, 0.2);
        assert_abs_diff_eq!(sz, 3416.4602, epsilon = 5e-5);
        assert_abs_diff_eq!(frohlich_tangential_x(3.0, 1e3, 0.1, 0.0, 0.2).zz, 3416.4602, epsilon = 5e-5);
        assert_abs_diff_eq!(frohlich_tangential_x(4.0, 1e3, 0.1, 0.0, 0.2).zz, 2037.1833, epsilon = 5e-5);
    }

    #[test]
    fn frohlich_tangential_at_nu3_matches_exact_cerruti_components() {
        for &(dx, dy, z) in &[(0.1, 0.0, 0.2), (-0.3, 0.2, 0.1), (0.05, -0.4, 0.3)] {
            let f = frohlich_tangential_x(3.0, 500.0, dx, dy, z);
            let (sz, txz, tyz) = cerruti_exact(500.0, dx, dy, z);
            assert_relative_eq!(f.zz, sz, max_relative = 1e-12);
            assert_relative_eq!(f.xz, txz, max_relative = 1e-12);
            assert_relative_eq!(f.yz, tyz, max_relative = 1e-12);
        }
    }

    #[test]
    fn tangential_load_compresses_ahead_and_pulls_behind() {
        assert!(frohlich_tangential_x(4.0, 1e3, 0.1, 0.0, 0.2).zz > 0.0);
        assert!(frohlich_tangential_x(4.0, 1e3, -0.1, 0.0, 0.2).zz < 0.0);
        let y = frohlich_tangential_y(4.0, 1e3, 0.0, 0.1, 0.2);
        let x = frohlich_tangential_x(4.0, 1e3, 0.1, 0.0, 0.2);
        assert_relative_eq!(y.zz, x.zz, max_relative = 1e-14);
        assert_relative_eq!(y.yz, x.xz, max_relative = 1e-14);
    }

    /// ∬ f dA over the whole plane at depth z, in polar coordinates with r = z tan θ.
    fn plane_integral(z: f64, f: impl Fn(f64, f64) -> f64) -> f64 {
        let gl = GaussLegendre::new(96);
        let mut sum = 0.0;
        // θ ∈ [0, π/2) split in three for the steep tail, φ ∈ [0, 2π) in eight.
        for &(t0, t1) in &[(0.0, 1.0), (1.0, 1.45), (1.45, 0.5 * PI - 1e-7)] {
            for sector in 0..8 {
                let p0 = sector as f64 * PI / 4.0;
                sum += gl.integrate_2d(t0, t1, p0, p0 + PI / 4.0, |t, p| {
                    let r = z * t.tan();
                    let jac = z * z * t.tan() / t.cos().powi(2);
                    f(r * p.cos(), r * p.sin()) * jac
                });
            }
        }
        sum
    }

    #[test]
    fn equilibrium_of_normal_and_tangential_loads_over_a_plane() {
        for nu in [3.0, 3.5, 4.0, 5.0, 6.0] {
            for z in [0.05, 0.4] {
                let fz = plane_integral(z, |x, y| frohlich_normal(nu, 1000.0, x, y, z).zz);
                assert_relative_eq!(fz, 1000.0, max_relative = 2e-5);
                let tx = plane_integral(z, |x, y| frohlich_tangential_x(nu, 1000.0, x, y, z).xz);
                assert_relative_eq!(tx, 1000.0, max_relative = 2e-5);
                // A tangential load puts no net vertical force on a plane, and no τ_yz.
                let sz = plane_integral(z, |x, y| frohlich_tangential_x(nu, 1000.0, x, y, z).zz);
                assert!(sz.abs() < 1e-6 * 1000.0, "ν={nu}: ∬σ_z of Q = {sz}");
                let ty = plane_integral(z, |x, y| frohlich_tangential_x(nu, 1000.0, x, y, z).yz);
                assert!(ty.abs() < 1e-6 * 1000.0);
            }
        }
    }

    #[test]
    fn invariants_of_a_uniaxial_state() {
        let s = Stress::uniaxial(3.0, [0.0, 0.6, 0.8]);
        assert_relative_eq!(s.mean(), 1.0, max_relative = 1e-14);
        assert_relative_eq!(s.deviator_q(), 3.0, max_relative = 1e-12);
        let hydro = Stress { xx: 5.0, yy: 5.0, zz: 5.0, ..Default::default() };
        assert_eq!(hydro.deviator_q(), 0.0);
    }
}
