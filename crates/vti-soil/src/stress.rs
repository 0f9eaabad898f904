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

    /// The tensor turned by `theta_rad` about the vertical: R σ Rᵀ, R the rotation by θ in the
    /// horizontal plane (the stress a load turned by θ puts at the turned point).
    pub fn turned(self, theta_rad: f64) -> Stress {
        let (sn, c) = theta_rad.sin_cos();
        Stress {
            xx: c * c * self.xx - 2.0 * c * sn * self.xy + sn * sn * self.yy,
            yy: sn * sn * self.xx + 2.0 * c * sn * self.xy + c * c * self.yy,
            zz: self.zz,
            xy: c * sn * (self.xx - self.yy) + (c * c - sn * sn) * self.xy,
            xz: c * self.xz - sn * self.yz,
            yz: sn * self.xz + c * self.yz,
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
/// the load (dx > 0), tensile behind it. [`frohlich_tangential`] along (1, 0), to the bit.
#[inline]
pub fn frohlich_tangential_x(nu: f64, q_x: f64, dx: f64, dy: f64, z: f64) -> Stress {
    frohlich_tangential(nu, q_x, [1.0, 0.0], dx, dy, z)
}

/// The Fröhlich-type tangential kernel of a traction `q` (N) along the horizontal unit vector
/// `dir` (docs/PHYSICS.md §2.5): cosα = (d_h · ê)/R. The kernel is not linear in ê for ν ≠ 3,
/// so a traction at a heading is not the sum of its x and y parts through the x kernel (at 45°
/// that gives 0.707× the stress at ν = 4, 0.5× at ν = 5).
#[inline]
pub fn frohlich_tangential(nu: f64, q: f64, dir: [f64; 2], dx: f64, dy: f64, z: f64) -> Stress {
    let r2 = dx * dx + dy * dy + z * z;
    if r2 <= 0.0 {
        return Stress::default();
    }
    let r = r2.sqrt();
    let cos_a = (dx * dir[0] + dy * dir[1]) / r;
    let sigma_r = nu * q * cos_a.abs().powf(nu - 2.0) * cos_a.signum() / (2.0 * PI * r2);
    if cos_a == 0.0 {
        return Stress::default();
    }
    Stress::uniaxial(sigma_r, [dx / r, dy / r, z / r])
}

/// The k-th angular harmonic (k odd) of the tangential kernel for a unit traction:
/// σ_R = ν (ρ/R)^(ν−2) cos kφ / (2π R²), uniaxial along the ray, φ the azimuth of the
/// horizontal offset (ρ its length). With the coefficients a_k of
/// [`tangential_harmonic_coefficients`], a traction Q at heading θ is
/// Q Σ_k a_k [cos kθ C_k + sin kθ S_k], S_k the harmonic with sin kφ (docs/PHYSICS.md §2.5).
/// Smooth across the line d_h ⊥ ê where the kernel itself has a kink; 0 straight below the load.
#[inline]
pub fn tangential_harmonic(nu: f64, k: u32, dx: f64, dy: f64, z: f64) -> Stress {
    let rho2 = dx * dx + dy * dy;
    if rho2 <= 0.0 {
        return Stress::default();
    }
    let (rho, r2) = (rho2.sqrt(), rho2 + z * z);
    let r = r2.sqrt();
    let (c, s) = (dx / rho, dy / rho);
    // cos kφ as the real part of (c + i s)^k.
    let (mut re, mut im) = (c, s);
    for _ in 1..k {
        (re, im) = (re * c - im * s, re * s + im * c);
    }
    let sigma_r = nu * (rho / r).powf(nu - 2.0) * re / (2.0 * PI * r2);
    Stress::uniaxial(sigma_r, [dx / r, dy / r, z / r])
}

/// Fourier coefficients a_1, a_3, …, a_(2n−1) of the angular factor
/// |cos ψ|^(ν−2) sign(cos ψ) = Σ a_k cos kψ (k odd; docs/PHYSICS.md §2.5):
/// a_k = (4/π) ∫₀^{π/2} cos^(ν−2)ψ cos kψ dψ, by Wallis' integral for k = 1 and the recurrence
/// I_(k+2) = I_k (p − k)/(p + k + 2), p = ν − 2. The series ends at k = ν − 2 for odd integer
/// ν − 2 (ν = 3: a_1 = 1; ν = 5: 3/4, 1/4) and decays as k^−(ν−1) otherwise.
pub fn tangential_harmonic_coefficients(nu: f64, n: usize) -> Vec<f64> {
    let p = nu - 2.0;
    // ∫₀^{π/2} cos^(p+1) = (√π / 2) Γ((p + 2)/2) / Γ((p + 3)/2).
    let mut i_k = 0.5 * PI.sqrt() * (ln_gamma(0.5 * (p + 2.0)) - ln_gamma(0.5 * (p + 3.0))).exp();
    let mut out = Vec::with_capacity(n);
    for h in 0..n {
        let k = (2 * h + 1) as f64;
        out.push(4.0 / PI * i_k);
        i_k *= (p - k) / (p + k + 2.0);
    }
    out
}

/// ln Γ(x) for x > 0 (Lanczos, g = 7, 9 terms: ~1e-15 relative).
fn ln_gamma(x: f64) -> f64 {
    const G: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // Reflection: Γ(x) Γ(1 − x) = π / sin πx.
        return (PI / (PI * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = G[0];
    for (i, g) in G.iter().enumerate().skip(1) {
        a += g / (x + i as f64);
    }
    let t = x + 7.5;
    0.5 * (2.0 * PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// The weights of the harmonics k = 3, 5, …, 2n − 1 for a traction (`q_x`, `q_y`) (N or Pa)
/// when the kernels are the x kernel G₀, its transpose G₉₀ and the harmonic tables
/// A_k = a_k C_k with their transposes: the traction's field is
/// q_x G₀ + q_y G₉₀ + Σ_k [c_k A_k + s_k A_kᵀ] with c_k = |Q| cos kθ − q_x and
/// s_k = |Q| sin kθ sin(kπ/2) − q_y, written into `out` as (c_3, s_3, c_5, s_5, …).
/// Every harmonic up to 2n − 1 is then exact and the rest of the series is taken as the x/y
/// split takes it, so a traction along x or y (both weights exactly 0) keeps the exact x
/// kernel. Computed with complex powers, so the weights are exactly 0 on the axes.
pub fn heading_weights(q_x: f64, q_y: f64, out: &mut [f64]) {
    out.fill(0.0);
    if q_x == 0.0 || q_y == 0.0 {
        return;
    }
    let m = q_x.hypot(q_y);
    let (c, s) = (q_x / m, q_y / m);
    let (c2, s2) = (c * c - s * s, 2.0 * c * s);
    let (mut re, mut im) = (c, s);
    for (h, w) in out.chunks_exact_mut(2).enumerate() {
        (re, im) = (re * c2 - im * s2, re * s2 + im * c2);
        let sign = if h % 2 == 0 { -1.0 } else { 1.0 };
        w[0] = m * re - q_x;
        w[1] = sign * m * im - q_y;
    }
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

    /// The x kernel evaluated in the frame of a traction at heading θ, turned back: the closed
    /// form "in the load's own frame".
    fn turned_x_kernel(nu: f64, q: f64, theta: f64, dx: f64, dy: f64, z: f64) -> Stress {
        let (s, c) = theta.sin_cos();
        // The offset in the load's frame (x' along the traction).
        frohlich_tangential_x(nu, q, c * dx + s * dy, -s * dx + c * dy, z).turned(theta)
    }

    #[test]
    fn a_traction_at_any_heading_is_the_x_kernel_in_its_own_frame() {
        for nu in [3.0, 4.0, 4.5, 6.0] {
            for deg in [0.0f64, 17.0, 30.0, 45.0, 90.0, 135.0, 200.0, 333.0] {
                let t = deg.to_radians();
                for &(dx, dy, z) in &[(0.1, 0.0, 0.2), (-0.3, 0.2, 0.1), (0.05, -0.4, 0.3), (0.2, 0.2, 0.05)] {
                    let got = frohlich_tangential(nu, 700.0, [t.cos(), t.sin()], dx, dy, z).to_array();
                    let want = turned_x_kernel(nu, 700.0, t, dx, dy, z).to_array();
                    let scale = want.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                    for (g, w) in got.iter().zip(want) {
                        assert!((g - w).abs() <= 1e-9 * scale, "ν {nu} at {deg}°, ({dx}, {dy}, {z}): {g} vs {w}");
                    }
                }
            }
        }
        // The case: 1 kN at 45°, 0.1 m ahead along the traction and 0.2 m deep, against
        // the same traction along x: the x/y split gives 0.707× (ν = 4) and 0.5× (ν = 5).
        let (d, z) = (0.1 / 2f64.sqrt(), 0.2);
        for (nu, split) in [(4.0, 0.5f64.sqrt()), (5.0, 0.5)] {
            let along = frohlich_tangential_x(nu, 1e3, 0.1, 0.0, z).zz;
            let diagonal = frohlich_tangential(nu, 1e3, [0.5f64.sqrt(); 2], d, d, z).zz;
            assert_relative_eq!(diagonal, along, max_relative = 1e-12);
            let q = 1e3 * 0.5f64.sqrt();
            let xy = frohlich_tangential_x(nu, q, d, d, z).zz + frohlich_tangential_y(nu, q, d, d, z).zz;
            assert_relative_eq!(xy / along, split, max_relative = 1e-12);
        }
    }

    #[test]
    fn harmonic_coefficients_of_the_closed_forms() {
        use std::f64::consts::PI;
        let c3 = tangential_harmonic_coefficients(3.0, 4);
        assert_relative_eq!(c3[0], 1.0, max_relative = 1e-14);
        assert!(c3[1..].iter().all(|a| *a == 0.0), "ν = 3: {c3:?}");
        let c4 = tangential_harmonic_coefficients(4.0, 3);
        for (a, e) in c4.iter().zip([8.0 / (3.0 * PI), 8.0 / (15.0 * PI), -8.0 / (105.0 * PI)]) {
            assert_relative_eq!(*a, e, max_relative = 1e-13);
        }
        let c5 = tangential_harmonic_coefficients(5.0, 4);
        assert_relative_eq!(c5[0], 0.75, max_relative = 1e-13);
        assert_relative_eq!(c5[1], 0.25, max_relative = 1e-13);
        assert!(c5[2..].iter().all(|a| *a == 0.0));
        // Any ν: the Fourier integral by quadrature (smooth pieces either side of nothing: the
        // factor is cos^(ν−2) on [0, π/2]).
        let gl = GaussLegendre::new(64);
        for nu in [2.5, 3.7, 4.5, 6.3] {
            let a = tangential_harmonic_coefficients(nu, 6);
            for (h, a) in a.iter().enumerate() {
                let k = (2 * h + 1) as f64;
                let t = |t: f64| 0.5 * PI - t * t;
                // ψ = π/2 − t² takes the endpoint's t^(ν−2) behaviour into a smooth integrand.
                let i = gl.integrate(0.0, (0.5 * PI).sqrt(), |s| t(s).cos().powf(nu - 2.0) * (k * t(s)).cos() * 2.0 * s);
                assert_abs_diff_eq!(*a, 4.0 / PI * i, epsilon = 1e-9);
            }
        }
    }

    /// The assembled field of a traction (q_x, q_y) from the x kernel, its transpose and the
    /// harmonics with [`heading_weights`], at a point.
    fn assembled(nu: f64, n: usize, q: [f64; 2], dx: f64, dy: f64, z: f64) -> Stress {
        let a = tangential_harmonic_coefficients(nu, n);
        let mut w = vec![0.0; 2 * (n - 1)];
        heading_weights(q[0], q[1], &mut w);
        let mut s = frohlich_tangential_x(nu, q[0], dx, dy, z).add_scaled(1.0, frohlich_tangential_y(nu, q[1], dx, dy, z));
        for h in 1..n {
            let k = 2 * h as u32 + 1;
            let c = tangential_harmonic(nu, k, dx, dy, z);
            let t = transpose_xy(tangential_harmonic(nu, k, dy, dx, z));
            s = s.add_scaled(a[h] * w[2 * (h - 1)], c).add_scaled(a[h] * w[2 * (h - 1) + 1], t);
        }
        s
    }

    #[test]
    fn harmonics_assemble_the_kernel_at_any_heading() {
        let points = [(0.1, 0.0, 0.2), (-0.3, 0.2, 0.1), (0.05, -0.4, 0.3), (0.2, 0.2, 0.05), (0.0, 0.15, 0.1)];
        for deg in [0.0f64, 30.0, 45.0, 60.0, 90.0, 123.0, 180.0, 250.0] {
            let t = deg.to_radians();
            let q = [1e3 * t.cos(), 1e3 * t.sin()];
            for &(dx, dy, z) in &points {
                let exact = frohlich_tangential(5.0, 1e3, [t.cos(), t.sin()], dx, dy, z).to_array();
                let scale = exact.iter().fold(1e-12f64, |m, v| m.max(v.abs()));
                // ν = 5: the series ends at k = 3, so two harmonics are exact at every heading.
                for (g, e) in assembled(5.0, 2, q, dx, dy, z).to_array().iter().zip(exact) {
                    assert!((g - e).abs() <= 1e-9 * scale, "ν 5 at {deg}°: {g} vs {e}");
                }
                // ν = 3: the x/y split itself is exact.
                let exact3 = frohlich_tangential(3.0, 1e3, [t.cos(), t.sin()], dx, dy, z).to_array();
                for (g, e) in assembled(3.0, 1, q, dx, dy, z).to_array().iter().zip(exact3) {
                    assert!((g - e).abs() <= 1e-9 * exact3.iter().fold(1e-12f64, |m, v| m.max(v.abs())));
                }
            }
        }
        // ν = 4 has an infinite series: along the axes the assembly is the exact x kernel to the
        // bit (the harmonics' weights are exactly 0); in between, four harmonics take the
        // relative L2 error of σ_z over a ring from the split's 40 % to under 1 %.
        for &(dx, dy, z) in &points {
            for (q, e) in [
                ([1e3, 0.0], frohlich_tangential_x(4.0, 1e3, dx, dy, z)),
                ([0.0, -1e3], frohlich_tangential_y(4.0, -1e3, dx, dy, z)),
            ] {
                assert_eq!(assembled(4.0, 4, q, dx, dy, z), e.add_scaled(1.0, Stress::default()));
            }
        }
        let ring_error = |n: usize, deg: f64| {
            let t = deg.to_radians();
            let (mut num, mut den) = (0.0, 0.0);
            for m in 0..360 {
                let phi = (m as f64 + 0.5).to_radians();
                let (dx, dy) = (0.2 * phi.cos(), 0.2 * phi.sin());
                let e = frohlich_tangential(4.0, 1e3, [t.cos(), t.sin()], dx, dy, 0.2).zz;
                let g = assembled(4.0, n, [1e3 * t.cos(), 1e3 * t.sin()], dx, dy, 0.2).zz;
                num += (g - e).powi(2);
                den += e * e;
            }
            (num / den).sqrt()
        };
        let split = ring_error(1, 45.0);
        assert!(split > 0.3, "the x/y split at 45°: {split}");
        for deg in [10.0, 22.5, 30.0, 45.0, 67.0] {
            let e = ring_error(4, deg);
            assert!(e < 0.01, "four harmonics at {deg}°: {e}");
        }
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
    fn a_turned_tensor_keeps_its_invariants() {
        let s = frohlich_normal(4.0, 1e3, 0.1, 0.05, 0.3).add_scaled(0.3, frohlich_tangential_x(4.0, 1e3, 0.1, 0.05, 0.3));
        for deg in [30.0f64, 90.0, 200.0] {
            let t = s.turned(deg.to_radians());
            assert_relative_eq!(t.mean(), s.mean(), max_relative = 1e-12);
            assert_relative_eq!(t.deviator_q(), s.deviator_q(), max_relative = 1e-12);
        }
        // A quarter turn exchanges the axes: (x, y) → (y, −x).
        let q = s.turned(std::f64::consts::FRAC_PI_2);
        assert_relative_eq!(q.xx, s.yy, max_relative = 1e-12);
        assert_relative_eq!(q.yz, s.xz, max_relative = 1e-12);
        assert_relative_eq!(q.xz, -s.yz, max_relative = 1e-12);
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
