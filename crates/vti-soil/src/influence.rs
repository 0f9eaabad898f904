//! Stress under uniformly loaded areas: exact cell integration of the point kernels
//! (PHYSICS.md §2.4) and the closed forms of a uniform circular load (§2.3).
//!
//! A cell's load treated as a point load at its centre is badly wrong near the surface (3.2×
//! at half a cell deep), so the terrain integrates each kernel over the loaded cell. The
//! integral over a rectangle is the signed sum of four corner rectangles, each integrated in
//! polar coordinates about the field point with the substitution ρ = z tan θ, which turns the
//! sharply peaked kernel into a smooth integrand in (θ, φ).

use crate::quadrature::GaussLegendre;
use crate::stress::{frohlich_normal, frohlich_tangential, frohlich_tangential_x, tangential_harmonic, transpose_xy, Stress};
use std::f64::consts::{FRAC_PI_2, PI};

/// The three unit-traction load kinds a surface cell carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoadKind {
    /// Normal pressure into the soil (Fröhlich).
    Normal,
    /// Tangential traction along +x (Fröhlich-type Cerruti).
    TangentialX,
    /// Tangential traction along +y.
    TangentialY,
}

/// Cell integration of the Fröhlich kernels for one concentration factor ν.
#[derive(Debug, Clone)]
pub struct CellIntegrator {
    nu: f64,
    gl: GaussLegendre,
    /// Lower-order rules for cells far from the field point: (minimum distance / cell size, rule).
    far: [(f64, GaussLegendre); 3],
}

/// Stress per unit traction (Pa per Pa) for each [`LoadKind`], in the order normal, x, y.
pub type Influence = [Stress; 3];

impl CellIntegrator {
    /// Points per direction of each (θ, φ) sub-rule; 20 gives ≲1e-8 relative error for the
    /// cell sizes and depths of a terrain grid (checked against a 48-point rule in tests).
    pub const DEFAULT_ORDER: usize = 20;

    /// An integrator for concentration factor `nu` (≥ 2; validated by the caller).
    pub fn new(nu: f64) -> Self {
        Self::with_order(nu, Self::DEFAULT_ORDER)
    }

    /// As [`CellIntegrator::new`] with a chosen quadrature order.
    pub fn with_order(nu: f64, order: usize) -> Self {
        CellIntegrator {
            nu,
            gl: GaussLegendre::new(order),
            // The nearest singularity of the kernel is at least the distance away; with the
            // orders below keep the error under 1e-8 of the cell value (tested against 48 points).
            far: [(6.0, GaussLegendre::new(6)), (3.0, GaussLegendre::new(8)), (1.0, GaussLegendre::new(12))],
        }
    }

    /// Concentration factor this integrator was made for.
    pub fn nu(&self) -> f64 {
        self.nu
    }

    /// Stress at depth `z` under the field point from a uniform unit traction (1 Pa) over the
    /// rectangle of load positions `[u0, u1] × [v0, v1]`, given relative to the field point's
    /// horizontal position (so the field point is at u = v = 0).
    pub fn rectangle(&self, u0: f64, u1: f64, v0: f64, v1: f64, z: f64) -> Influence {
        let nu = self.nu;
        let mut acc = [0.0f64; 18];
        self.integrate(u0, u1, v0, v1, z, &mut acc, |dx, dy, z, k| {
            k[..6].copy_from_slice(&frohlich_normal(nu, 1.0, dx, dy, z).to_array());
            k[6..12].copy_from_slice(&frohlich_tangential_x(nu, 1.0, dx, dy, z).to_array());
            k[12..].copy_from_slice(&transpose_xy(frohlich_tangential_x(nu, 1.0, dy, dx, z)).to_array());
        });
        let at = |k: usize| Stress::from_array(std::array::from_fn(|c| acc[6 * k + c]));
        [at(0), at(1), at(2)]
    }

    /// A square cell of side `size` whose centre is at horizontal offset (`cu`, `cv`) from the
    /// field point.
    pub fn square(&self, cu: f64, cv: f64, size: f64, z: f64) -> Influence {
        let h = 0.5 * size;
        self.rectangle(cu - h, cu + h, cv - h, cv + h, z)
    }

    /// The angular harmonics C_3, C_5, …, C_(2n+1) of the tangential kernel
    /// ([`crate::stress::tangential_harmonic`], unit traction, not scaled by a_k) integrated over
    /// the square cell of side `size` at offset (`cu`, `cv`), as [`CellIntegrator::square`].
    pub fn square_harmonics(&self, cu: f64, cv: f64, size: f64, z: f64, n: usize) -> Vec<Stress> {
        let (nu, h) = (self.nu, 0.5 * size);
        let mut acc = vec![0.0f64; 6 * n];
        self.integrate(cu - h, cu + h, cv - h, cv + h, z, &mut acc, |dx, dy, z, k| {
            for (m, out) in k.chunks_exact_mut(6).enumerate() {
                out.copy_from_slice(&tangential_harmonic(nu, 2 * m as u32 + 3, dx, dy, z).to_array());
            }
        });
        acc.chunks_exact(6).map(|c| Stress::from_array(std::array::from_fn(|i| c[i]))).collect()
    }

    /// The exact stress of a unit tangential traction along the horizontal unit vector `dir`
    /// ([`crate::stress::frohlich_tangential`]) over the square cell at offset (`cu`, `cv`):
    /// the reference the harmonic tables are measured against (docs/PHYSICS.md §2.5). The
    /// kernel has a kink on the line through the field point perpendicular to `dir`; the
    /// integral is taken in polar coordinates about the field point, split there and at the
    /// cell's corners, so every piece is smooth (for `dir` along x or y it equals
    /// [`CellIntegrator::square`]'s tangential kinds to ~1e-10). Like the corner integrals of
    /// `square`, it is good to ~1e-8 while the field point is a fifth of a cell or more from the
    /// cell's edge lines, less close to one (7e-5 at 6 mm inside an edge of a 1 m cell, 0.2 m
    /// deep); a terrain's elements sit at column centres, half a cell or more from every edge.
    pub fn square_along(&self, cu: f64, cv: f64, size: f64, z: f64, dir: [f64; 2]) -> Stress {
        let nu = self.nu;
        let h = 0.5 * size;
        let (u0, u1, v0, v1) = (cu - h, cu + h, cv - h, cv + h);
        let heading = dir[1].atan2(dir[0]);
        let kinks = [heading + FRAC_PI_2, heading - FRAC_PI_2];
        let du = u0.max(-u1).max(0.0);
        let dv = v0.max(-v1).max(0.0);
        let ratio = du.hypot(dv) / size;
        let far = self.far.iter().find(|(min, _)| ratio >= *min).map(|(_, r)| r);
        let mut acc = [0.0f64; 6];
        // Where the kink line misses a far cell, the integrand is smooth on it: a tensor rule.
        let side = |u: f64, v: f64| (u * dir[0] + v * dir[1]).signum();
        let crossed = [(u0, v1), (u1, v0), (u1, v1)].iter().any(|&(u, v)| side(u, v) != side(u0, v0));
        if let (Some(rule), false) = (far, crossed) {
            for (u, wu) in rule.points(u0, u1) {
                for (v, wv) in rule.points(v0, v1) {
                    let k = frohlich_tangential(nu, 1.0, dir, -u, -v, z).to_array();
                    for c in 0..6 {
                        acc[c] += k[c] * wu * wv;
                    }
                }
            }
            return Stress::from_array(acc);
        }
        polar_over_rectangle(far.unwrap_or(&self.gl), u0, u1, v0, v1, z, &kinks, |dx, dy, w| {
            let k = frohlich_tangential(nu, 1.0, dir, dx, dy, z).to_array();
            for c in 0..6 {
                acc[c] += k[c] * w;
            }
        });
        Stress::from_array(acc)
    }

    /// ∫ over the rectangle of the kernels `kernel` writes (6 components each) into `acc`: a
    /// tensor-product rule far from the field point, else four polar corner integrals.
    fn integrate(&self, u0: f64, u1: f64, v0: f64, v1: f64, z: f64, acc: &mut [f64], kernel: impl Fn(f64, f64, f64, &mut [f64])) {
        debug_assert!(u1 >= u0 && v1 >= v0 && z > 0.0);
        // Horizontal distance from the field point to the rectangle.
        let du = u0.max(-u1).max(0.0);
        let dv = v0.max(-v1).max(0.0);
        let ratio = du.hypot(dv) / (u1 - u0).max(v1 - v0);
        let mut k = vec![0.0f64; acc.len()];
        if let Some((_, rule)) = self.far.iter().find(|(min, _)| ratio >= *min) {
            // Far from the peak: a tensor-product rule on the rectangle is accurate, and avoids
            // the cancellation of four large corner integrals. The tangential kernels change
            // sign (with a kink for ν ≠ 3) on u = 0 and v = 0: split the rectangle there so each
            // piece is smooth.
            let split = |a: f64, b: f64| if a < 0.0 && b > 0.0 { vec![(a, 0.0), (0.0, b)] } else { vec![(a, b)] };
            for (a, b) in split(u0, u1) {
                for (c, d) in split(v0, v1) {
                    for (u, wu) in rule.points(a, b) {
                        for (v, wv) in rule.points(c, d) {
                            let w = wu * wv;
                            kernel(-u, -v, z, &mut k);
                            for (a, kv) in acc.iter_mut().zip(&k) {
                                *a += kv * w;
                            }
                        }
                    }
                }
            }
            return;
        }
        let mut corners = vec![vec![0.0f64; acc.len()]; 4];
        for ((a, b), out) in [(u1, v1), (u0, v1), (u1, v0), (u0, v0)].into_iter().zip(corners.iter_mut()) {
            self.corner(a, b, z, out, &mut k, &kernel);
        }
        for (c, a) in acc.iter_mut().enumerate() {
            *a = corners[0][c] - corners[1][c] - corners[2][c] + corners[3][c];
        }
    }

    /// Oriented integral over [0, a] × [0, b] (load coordinates) of the kernels, into `out`.
    fn corner(&self, a: f64, b: f64, z: f64, out: &mut [f64], k: &mut [f64], kernel: &impl Fn(f64, f64, f64, &mut [f64])) {
        if a == 0.0 || b == 0.0 {
            return;
        }
        let (sa, sb) = (a.signum(), b.signum());
        let (aa, bb) = (a.abs(), b.abs());
        let phi_split = bb.atan2(aa);
        for (p0, p1, upper) in [(0.0, phi_split, false), (phi_split, FRAC_PI_2, true)] {
            for (phi, wphi) in self.gl.points(p0, p1) {
                let (sp, cp) = phi.sin_cos();
                let rho_max = if upper { bb / sp } else { aa / cp };
                let theta_max = (rho_max / z).atan();
                for (theta, wt) in self.gl.points(0.0, theta_max) {
                    let (st, ct) = theta.sin_cos();
                    let rho = z * st / ct;
                    let jac = z * z * st / (ct * ct * ct) * wt * wphi;
                    // The load sits at (u, v); the field point is offset by (−u, −v) from it.
                    kernel(-sa * rho * cp, -sb * rho * sp, z, k);
                    for (o, kv) in out.iter_mut().zip(k.iter()) {
                        *o += kv * jac;
                    }
                }
            }
        }
        let sign = sa * sb;
        for o in out.iter_mut() {
            *o *= sign;
        }
    }
}

/// ∫ over the rectangle of load positions `[u0, u1] × [v0, v1]` (field point at the origin) in
/// polar coordinates about the field point, ρ = z tan θ: `f(dx, dy, weight)` at each node,
/// (dx, dy) the field point's offset from the load. The azimuth is split at the rectangle's
/// corners and at `breaks` (kinks of the integrand), so each piece is smooth.
fn polar_over_rectangle(
    rule: &GaussLegendre,
    u0: f64,
    u1: f64,
    v0: f64,
    v1: f64,
    z: f64,
    breaks: &[f64],
    mut f: impl FnMut(f64, f64, f64),
) {
    use std::f64::consts::TAU;
    let inside = u0 <= 0.0 && u1 >= 0.0 && v0 <= 0.0 && v1 >= 0.0;
    let corners = [(u0, v0), (u1, v0), (u1, v1), (u0, v1)];
    // The azimuth range: all around when the field point is inside, else the rectangle's
    // angular extent (< π) about its centre's direction.
    let (lo, hi) = if inside {
        (0.0, TAU)
    } else {
        let mid = (0.5 * (v0 + v1)).atan2(0.5 * (u0 + u1));
        let wrap = |a: f64| (a - mid + PI).rem_euclid(TAU) - PI;
        let offs = corners.map(|(u, v)| wrap(v.atan2(u)));
        (mid + offs.iter().cloned().fold(f64::INFINITY, f64::min), mid + offs.iter().cloned().fold(f64::NEG_INFINITY, f64::max))
    };
    let mut cuts: Vec<f64> = vec![lo, hi];
    for a in corners.iter().map(|&(u, v)| v.atan2(u)).chain(breaks.iter().copied()) {
        // Every copy of the angle 2π apart that falls inside (lo, hi).
        let base = a - TAU * ((a - lo) / TAU).floor();
        if base > lo && base < hi {
            cuts.push(base);
        }
    }
    cuts.sort_by(f64::total_cmp);
    for w in cuts.windows(2) {
        if w[1] - w[0] <= 1e-15 {
            continue;
        }
        for (phi, wphi) in rule.points(w[0], w[1]) {
            let (sp, cp) = phi.sin_cos();
            // Where the ray from the field point meets the rectangle (slabs in u and v).
            let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
            for (d, a, b) in [(cp, u0, u1), (sp, v0, v1)] {
                if d.abs() < 1e-300 {
                    if a > 0.0 || b < 0.0 {
                        t1 = -1.0;
                    }
                } else {
                    let (ta, tb) = (a / d, b / d);
                    t0 = t0.max(ta.min(tb));
                    t1 = t1.min(ta.max(tb));
                }
            }
            if t1 <= t0 {
                continue;
            }
            for (theta, wt) in rule.points((t0 / z).atan(), (t1 / z).atan()) {
                let (st, ct) = theta.sin_cos();
                let rho = z * st / ct;
                let jac = z * z * st / (ct * ct * ct) * wt * wphi;
                f(-rho * cp, -rho * sp, jac);
            }
        }
    }
}

/// σ_z at depth `z` under the field point from a unit normal traction over the rectangle
/// `[u0, u1] × [v0, v1]` (relative to the field point), by the closed-form radial integral
/// σ_z = (1/2π) ∫ (1 − c(φ)^ν) dφ, c = z/√(ρ_max(φ)² + z²). An independent check of
/// [`CellIntegrator`] and the reference for PHYSICS.md §2.4's influence table.
pub fn sigma_z_rectangle(nu: f64, u0: f64, u1: f64, v0: f64, v1: f64, z: f64) -> f64 {
    let gl = GaussLegendre::new(48);
    let corner = |a: f64, b: f64| -> f64 {
        if a == 0.0 || b == 0.0 {
            return 0.0;
        }
        let (aa, bb) = (a.abs(), b.abs());
        let split = bb.atan2(aa);
        let f = |phi: f64, upper: bool| {
            let rho = if upper { bb / phi.sin() } else { aa / phi.cos() };
            let c = z / (rho * rho + z * z).sqrt();
            1.0 - c.powf(nu)
        };
        let s = gl.integrate(0.0, split, |p| f(p, false)) + gl.integrate(split, FRAC_PI_2, |p| f(p, true));
        a.signum() * b.signum() * s / (2.0 * PI)
    };
    corner(u1, v1) - corner(u0, v1) - corner(u1, v0) + corner(u0, v0)
}

/// Closed forms on the axis of a uniform circular load q (Pa) of radius `a` (m) at depth `z`,
/// for concentration factor ν (PHYSICS.md §2.3): returns (σ_z, σ_x = σ_y) in Pa.
pub fn circular_load_axis(nu: f64, q: f64, a: f64, z: f64) -> (f64, f64) {
    let c = z / (a * a + z * z).sqrt();
    let sz = q * (1.0 - c.powf(nu));
    let horizontal = if (nu - 2.0).abs() < 1e-12 { -c.ln() } else { (1.0 - c.powf(nu - 2.0)) / (nu - 2.0) };
    let sx = 0.5 * nu * q * (horizontal - (1.0 - c.powf(nu)) / nu);
    (sz, sx)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::quadrature::GaussLegendre;
    use approx::{assert_abs_diff_eq, assert_relative_eq};

    const INCH: f64 = 0.0254;

    #[test]
    fn influence_table_of_physics_2_4() {
        // I = σ_z/q under the centre of a uniformly loaded 1-in square, ν = 4.
        #[allow(clippy::approx_constant, reason = "0.63661977 is the table's point-load value, not 2/π by intent")]
        let table = [
            (0.5, 0.79876133, 2.54647909),
            (1.0, 0.42012169, 0.63661977),
            (2.0, 0.14134265, 0.15915494),
            (6.0, 0.01744142, 0.01768388),
        ];
        let ci = CellIntegrator::new(4.0);
        for (depth_in, exact, point) in table {
            let z = depth_in * INCH;
            let h = 0.5 * INCH;
            // The table gives 8 decimals.
            assert_abs_diff_eq!(sigma_z_rectangle(4.0, -h, h, -h, h, z), exact, epsilon = 5e-9);
            assert_abs_diff_eq!(ci.square(0.0, 0.0, INCH, z)[0].zz, exact, epsilon = 5e-9);
            // The point-load value the table contrasts it with: P = q·A at the centre.
            let p = crate::stress::frohlich_sigma_z(4.0, INCH * INCH, 0.0, 0.0, z);
            assert_abs_diff_eq!(p, point, epsilon = 5e-9);
        }
    }

    #[test]
    fn off_centre_cells_agree_with_closed_radial_integral() {
        let ci = CellIntegrator::new(4.5);
        for &(cu, cv, z) in &[(0.3, 0.0, 0.5), (1.0, 1.0, 0.5), (-2.0, 0.5, 1.5), (0.4, -0.45, 0.2), (5.0, -3.0, 0.5)] {
            let got = ci.square(cu, cv, 1.0, z)[0].zz;
            let exact = sigma_z_rectangle(4.5, cu - 0.5, cu + 0.5, cv - 0.5, cv + 0.5, z);
            // The reference sums four O(0.1) corner integrals: ~1e-15 absolute.
            assert_relative_eq!(got, exact, max_relative = 1e-9, epsilon = 1e-14);
        }
    }

    #[test]
    fn default_order_is_converged() {
        let lo = CellIntegrator::new(4.0);
        let hi = CellIntegrator::with_order(4.0, 48);
        // The reference uses 48-point rules everywhere, also for the far cells.
        let hi = CellIntegrator {
            far: [(1.0, GaussLegendre::new(48)), (1.0, GaussLegendre::new(48)), (1.0, GaussLegendre::new(48))],
            ..hi
        };
        for &(cu, cv, z) in &[
            (2.5, 0.0, 0.5),
            (3.0, 3.0, 0.5),
            (4.5, 0.0, 0.5),
            (9.0, -4.0, 0.5),
            (20.0, 1.0, 0.5),
            (3.0, 0.0, 10.0),
            (0.0, 0.0, 0.5),
            (1.0, 0.0, 0.5),
            (1.5, 0.0, 0.5),
            (1.5, 1.5, 0.5),
            (2.0, 3.0, 0.5),
            (0.0, 0.0, 3.0),
            (7.0, 1.0, 0.5),
        ] {
            let (a, b) = (lo.square(cu, cv, 1.0, z), hi.square(cu, cv, 1.0, z));
            for k in 0..3 {
                let scale = b[k].to_array().iter().fold(0.0f64, |m, v| m.max(v.abs()));
                for (x, y) in a[k].to_array().iter().zip(b[k].to_array()) {
                    assert!((x - y).abs() <= 1e-8 * scale.max(1e-12), "kind {k} at ({cu},{cv},{z}): {x} vs {y}");
                }
            }
        }
    }

    #[test]
    fn far_cells_equal_a_direct_cartesian_quadrature_and_tend_to_point_loads() {
        let ci = CellIntegrator::new(4.0);
        let cell = ci.square(6.0, 2.0, 1.0, 4.0);
        // Far from the singularity a plain tensor-product rule over the cell is accurate.
        let gl = GaussLegendre::new(16);
        let direct = |f: &dyn Fn(f64, f64) -> f64| gl.integrate_2d(5.5, 6.5, 1.5, 2.5, |u, v| f(-u, -v));
        let dn = direct(&|dx, dy| frohlich_normal(4.0, 1.0, dx, dy, 4.0).zz);
        let dxz = direct(&|dx, dy| frohlich_normal(4.0, 1.0, dx, dy, 4.0).xz);
        let dt = direct(&|dx, dy| frohlich_tangential_x(4.0, 1.0, dx, dy, 4.0).zz);
        assert_relative_eq!(cell[0].zz, dn, max_relative = 1e-9);
        assert_relative_eq!(cell[0].xz, dxz, max_relative = 1e-9);
        assert_relative_eq!(cell[1].zz, dt, max_relative = 1e-9);
        // And the midpoint (point-load) value is within a few per cent at 7.5 cells.
        let pn = frohlich_normal(4.0, 1.0, -6.0, -2.0, 4.0);
        assert_relative_eq!(cell[0].zz, pn.zz, max_relative = 3e-2);
    }

    #[test]
    fn mirror_symmetries_of_cell_influence() {
        let ci = CellIntegrator::new(4.0);
        let a = ci.square(1.0, 2.0, 1.0, 0.7);
        let mx = ci.square(-1.0, 2.0, 1.0, 0.7);
        // Normal load: mirroring x flips xy and xz.
        assert_relative_eq!(mx[0].zz, a[0].zz, max_relative = 1e-12);
        assert_relative_eq!(mx[0].xz, -a[0].xz, max_relative = 1e-12);
        assert_relative_eq!(mx[0].xy, -a[0].xy, max_relative = 1e-12);
        // Tangential x load: mirroring x flips the sign of σ_R.
        assert_relative_eq!(mx[1].zz, -a[1].zz, max_relative = 1e-12);
        assert_relative_eq!(mx[1].xz, a[1].xz, max_relative = 1e-12);
        // Tangential y is tangential x with the axes exchanged.
        let t = ci.square(2.0, 1.0, 1.0, 0.7);
        assert_relative_eq!(t[2].zz, a[1].zz, max_relative = 1e-12);
        assert_relative_eq!(t[2].yz, a[1].xz, max_relative = 1e-12);
    }

    #[test]
    fn a_cell_along_any_heading() {
        let ci = CellIntegrator::new(4.0);
        let three = CellIntegrator::new(3.0);
        let close = |a: Stress, b: Stress, tol: f64, what: &str| {
            let (a, b) = (a.to_array(), b.to_array());
            let scale = b.iter().fold(1e-14f64, |m, v| m.max(v.abs()));
            for (x, y) in a.iter().zip(b) {
                assert!((x - y).abs() <= tol * scale, "{what}: {a:?} vs {b:?}");
            }
        };
        // Near, under and far cells, and cells the kink line crosses.
        for &(cu, cv, z) in &[
            (0.0, 0.0, 0.5),
            (1.0, 0.0, 0.5),
            (0.6, 0.3, 0.2),
            (2.0, 3.0, 0.5),
            (-4.0, 1.0, 0.7),
            (7.0, -7.0, 0.5),
            (0.0, 3.0, 2.0),
        ] {
            let sq = ci.square(cu, cv, 1.0, z);
            // Along the axes the polar integral equals the corner/cartesian one.
            close(ci.square_along(cu, cv, 1.0, z, [1.0, 0.0]), sq[1], 1e-9, "x");
            close(ci.square_along(cu, cv, 1.0, z, [0.0, 1.0]), sq[2], 1e-9, "y");
            close(ci.square_along(cu, cv, 1.0, z, [-1.0, 0.0]), Stress::default().add_scaled(-1.0, sq[1]), 1e-9, "−x");
            // At ν = 3 the kernel is linear in the direction.
            let s3 = three.square(cu, cv, 1.0, z);
            for deg in [30.0f64, 45.0, 160.0] {
                let (sn, cs) = deg.to_radians().sin_cos();
                let lin = s3[1].add_scaled(sn / cs, s3[2]);
                close(three.square_along(cu, cv, 1.0, z, [cs, sn]), Stress::default().add_scaled(cs, lin), 1e-9, "ν = 3");
            }
            // Converged: the default rules against 48-point ones everywhere.
            let hi = CellIntegrator {
                far: std::array::from_fn(|_| (1.0, GaussLegendre::new(48))),
                ..CellIntegrator::with_order(4.0, 48)
            };
            for deg in [30.0f64, 45.0, 100.0] {
                let d = [deg.to_radians().cos(), deg.to_radians().sin()];
                close(ci.square_along(cu, cv, 1.0, z, d), hi.square_along(cu, cv, 1.0, z, d), 1e-8, "order");
            }
            // The harmonics, integrated like the kernels, converge too.
            let (a, b) = (ci.square_harmonics(cu, cv, 1.0, z, 3), hi.square_harmonics(cu, cv, 1.0, z, 3));
            for (a, b) in a.into_iter().zip(b) {
                close(a, b, 1e-8, "harmonics");
            }
        }
    }

    #[test]
    fn circular_load_table_of_physics_2_3() {
        let table = [(0.05, 96.0, 32.0), (0.10, 75.0, 12.5), (0.20, 36.0, 2.0), (0.30, 19.0, 0.5)];
        for (z, sz, sx) in table {
            let (a, b) = circular_load_axis(4.0, 100e3, 0.1, z);
            assert_relative_eq!(a / 1e3, sz, max_relative = 1e-12);
            assert_relative_eq!(b / 1e3, sx, max_relative = 1e-12);
        }
    }

    #[test]
    fn refining_a_disc_of_cells_converges_to_the_circular_closed_form() {
        // A disc of radius 0.1 m built from square cells of decreasing size.
        let (q, a, z) = (1.0, 0.1, 0.1);
        let (exact_z, exact_x) = circular_load_axis(4.0, q, a, z);
        let ci = CellIntegrator::with_order(4.0, 8);
        let mut errors = Vec::new();
        for n in [4, 8, 16] {
            let s = a / n as f64;
            let (mut sz, mut sx) = (0.0, 0.0);
            for i in -n..n {
                for j in -n..n {
                    let (cu, cv) = ((i as f64 + 0.5) * s, (j as f64 + 0.5) * s);
                    if cu * cu + cv * cv <= a * a {
                        let inf = ci.square(cu, cv, s, z)[0];
                        sz += inf.zz;
                        sx += inf.xx;
                    }
                }
            }
            errors.push(((sz - exact_z) / exact_z).abs().max(((sx - exact_x) / exact_x).abs()));
        }
        assert!(errors[2] < errors[0], "no convergence: {errors:?}");
        assert!(errors[2] < 0.02, "16 cells per radius still off by {:.3}", errors[2]);
    }
}
