//! High-frequency surface detail superimposed on the base heightmap: a NURBS surface read from
//! a file (the paper's approach), and random roughness of an ISO 8608 class.

use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use vti_terrain::Cause;

/// Why a detail layer cannot be read or generated. The I/O or parser's error is kept whole in
/// `cause` (downcast it with [`Cause::get`]) and shown in this message, as the terrain config's
/// errors show the readers' (not as a source, which would print it twice).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DetailError {
    /// The NURBS file cannot be read.
    #[error("{}: cannot read: {cause}", path.display())]
    Read { path: PathBuf, cause: Cause },
    /// The NURBS file is not a NURBS surface in TOML (the parser's error names the line).
    #[error("{}: not a NURBS surface: {cause}", path.display())]
    Parse { path: PathBuf, cause: Cause },
    /// The NURBS surface is read but not well formed.
    #[error("{}: {problem}", path.display())]
    Nurbs { path: PathBuf, problem: NurbsError },
    /// The roughness cannot be generated.
    #[error(transparent)]
    Roughness(#[from] RoughnessError),
}

/// What is wrong with a NURBS surface (the first problem found).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NurbsError {
    #[error("degree_{axis} = {degree}: allowed 1 to {MAX_DEGREE}")]
    Degree { axis: char, degree: usize },
    #[error("{points} control points along {axis}: degree {degree} needs at least {}", degree + 1)]
    TooFewPoints { axis: char, points: usize, degree: usize },
    #[error("knots_{axis} has {got} values: {points} points of degree {degree} need {}", points + degree + 1)]
    KnotCount { axis: char, got: usize, points: usize, degree: usize },
    #[error("knots_{axis} must be finite and non-decreasing")]
    KnotOrder { axis: char },
    #[error("knots_{axis}: the domain [k_p, k_n] is empty")]
    EmptyDomain { axis: char },
    #[error("points row {row} has {got} points, row 0 has {expected}")]
    Ragged { row: usize, got: usize, expected: usize },
    #[error("a control point is not finite")]
    NonFinitePoint,
    #[error("weights must be {rows} rows of {columns}, like points")]
    WeightShape { rows: usize, columns: usize },
    #[error("weights must be finite and > 0")]
    BadWeight,
}

/// Why ISO 8608 roughness cannot be generated from its parameters.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RoughnessError {
    #[error("ISO 8608 class `{0}`: allowed A to H")]
    Class(char),
    #[error("period_m {period_m} and sample_m {sample_m}: need sample_m > 0 and period_m ≥ 4·sample_m")]
    Sampling { period_m: f64, sample_m: f64 },
    #[error("waviness {0}: allowed 1 to 4 (ISO 8608 uses 2)")]
    Waviness(f64),
    #[error("{0} samples per period: at most 4096 (raise sample_m or lower period_m)")]
    TooManySamples(usize),
}

/// One detail layer of a terrain's surface (config).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Detail {
    /// A NURBS surface from a TOML file (see [`NurbsSurface`]); its z is added where its (x, y)
    /// footprint covers the point, nothing elsewhere.
    Nurbs { path: PathBuf },
    /// Random roughness of ISO 8608 class `class` (A–H): a periodic field of `period_m`
    /// sampled every `sample_m`, displacement PSD Gd(n) = Gd(n0)(n/n0)^−`waviness` along x.
    Iso8608 {
        class: char,
        #[serde(default)]
        seed: u64,
        #[serde(default = "default_period")]
        period_m: f64,
        #[serde(default = "default_sample")]
        sample_m: f64,
        #[serde(default = "default_waviness")]
        waviness: f64,
    },
}

fn default_period() -> f64 {
    25.6
}
fn default_sample() -> f64 {
    0.05
}
fn default_waviness() -> f64 {
    2.0
}

impl Detail {
    /// Makes a relative NURBS path relative to `dir`.
    pub fn anchor(&mut self, dir: &Path) {
        if let Detail::Nurbs { path } = self {
            if path.is_relative() {
                *path = dir.join(&*path);
            }
        }
    }

    /// Reads or generates the detail.
    pub fn resolve(&self) -> Result<ResolvedDetail, DetailError> {
        match self {
            Detail::Nurbs { path } => Ok(ResolvedDetail::Nurbs(Box::new(NurbsSurface::read(path)?))),
            Detail::Iso8608 { class, seed, period_m, sample_m, waviness } => {
                Ok(ResolvedDetail::Roughness(RoughnessField::iso8608(*class, *seed, *period_m, *sample_m, *waviness)?))
            }
        }
    }
}

/// A detail layer ready to evaluate.
#[derive(Debug, Clone)]
pub enum ResolvedDetail {
    Nurbs(Box<NurbsSurface>),
    Roughness(RoughnessField),
}

impl ResolvedDetail {
    /// Height added at (x, y), m.
    pub fn height(&self, x: f64, y: f64) -> f64 {
        match self {
            ResolvedDetail::Nurbs(n) => n.height_at(x, y).unwrap_or(0.0),
            ResolvedDetail::Roughness(r) => r.height(x, y),
        }
    }
}

/// A NURBS surface S(u, v) = Σ N_i,p(u) N_j,q(v) w_ij P_ij / Σ N_i,p(u) N_j,q(v) w_ij.
///
/// File (TOML): `degree_u`, `degree_v`, `knots_u`, `knots_v` (non-decreasing, clamped or not,
/// of length n + p + 1), `points` (`points[i][j] = [x, y, z]`, i along u) and optional
/// `weights` (`weights[i][j] > 0`, default 1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NurbsSurface {
    pub degree_u: usize,
    pub degree_v: usize,
    pub knots_u: Vec<f64>,
    pub knots_v: Vec<f64>,
    pub points: Vec<Vec<[f64; 3]>>,
    #[serde(default)]
    pub weights: Vec<Vec<f64>>,
}

/// The p + 1 non-zero B-spline basis functions at `u` in knot span `span` (Piegl & Tiller A2.2).
fn basis(knots: &[f64], p: usize, span: usize, u: f64, out: &mut [f64]) {
    let mut left = [0.0; 16];
    let mut right = [0.0; 16];
    out[0] = 1.0;
    for j in 1..=p {
        left[j] = u - knots[span + 1 - j];
        right[j] = knots[span + j] - u;
        let mut saved = 0.0;
        for r in 0..j {
            let temp = out[r] / (right[r + 1] + left[j - r]);
            out[r] = saved + right[r + 1] * temp;
            saved = left[j - r] * temp;
        }
        out[j] = saved;
    }
}

/// The knot span holding u (the last non-empty span for u at the domain's end).
fn find_span(knots: &[f64], p: usize, n: usize, u: f64) -> usize {
    if u >= knots[n] {
        return n - 1;
    }
    let (mut lo, mut hi) = (p, n);
    while hi - lo > 1 {
        let mid = (lo + hi) / 2;
        if u < knots[mid] {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    lo
}

/// Highest degree supported.
pub const MAX_DEGREE: usize = 15;

impl NurbsSurface {
    /// Reads and checks a NURBS file.
    pub fn read(path: &Path) -> Result<NurbsSurface, DetailError> {
        let text = std::fs::read_to_string(path).map_err(|e| DetailError::Read { path: path.into(), cause: Cause::new(e) })?;
        let s: NurbsSurface =
            toml::from_str(&text).map_err(|e| DetailError::Parse { path: path.into(), cause: Cause::new(e) })?;
        s.check().map_err(|problem| DetailError::Nurbs { path: path.into(), problem })?;
        Ok(s)
    }

    /// Number of control points along u and v.
    pub fn size(&self) -> [usize; 2] {
        [self.points.len(), self.points.first().map_or(0, Vec::len)]
    }

    /// Checks degrees, knots, net and weights; names the first problem.
    pub fn check(&self) -> Result<(), NurbsError> {
        let [nu, nv] = self.size();
        for (axis, degree, points, knots) in [('u', self.degree_u, nu, &self.knots_u), ('v', self.degree_v, nv, &self.knots_v)] {
            if degree == 0 || degree > MAX_DEGREE {
                return Err(NurbsError::Degree { axis, degree });
            }
            if points <= degree {
                return Err(NurbsError::TooFewPoints { axis, points, degree });
            }
            if knots.len() != points + degree + 1 {
                return Err(NurbsError::KnotCount { axis, got: knots.len(), points, degree });
            }
            if knots.iter().any(|k| !k.is_finite()) || knots.windows(2).any(|w| w[1] < w[0]) {
                return Err(NurbsError::KnotOrder { axis });
            }
            if knots[points] <= knots[degree] {
                return Err(NurbsError::EmptyDomain { axis });
            }
        }
        if let Some(row) = self.points.iter().position(|r| r.len() != nv) {
            return Err(NurbsError::Ragged { row, got: self.points[row].len(), expected: nv });
        }
        if self.points.iter().flatten().flatten().any(|c| !c.is_finite()) {
            return Err(NurbsError::NonFinitePoint);
        }
        if !self.weights.is_empty() {
            if self.weights.len() != nu || self.weights.iter().any(|r| r.len() != nv) {
                return Err(NurbsError::WeightShape { rows: nu, columns: nv });
            }
            if self.weights.iter().flatten().any(|w| !(w.is_finite() && *w > 0.0)) {
                return Err(NurbsError::BadWeight);
            }
        }
        Ok(())
    }

    fn weight(&self, i: usize, j: usize) -> f64 {
        if self.weights.is_empty() {
            1.0
        } else {
            self.weights[i][j]
        }
    }

    /// The parameter domain ([u0, u1], [v0, v1]).
    pub fn domain(&self) -> ([f64; 2], [f64; 2]) {
        let [nu, nv] = self.size();
        ([self.knots_u[self.degree_u], self.knots_u[nu]], [self.knots_v[self.degree_v], self.knots_v[nv]])
    }

    /// The rational basis R_ij(u, v) as (i0, j0, values (p+1)×(q+1)); they sum to one.
    pub fn rational_basis(&self, u: f64, v: f64) -> (usize, usize, Vec<f64>) {
        let [nu, nv] = self.size();
        let (p, q) = (self.degree_u, self.degree_v);
        let (su, sv) = (find_span(&self.knots_u, p, nu, u), find_span(&self.knots_v, q, nv, v));
        let (mut bu, mut bv) = ([0.0; 16], [0.0; 16]);
        basis(&self.knots_u, p, su, u, &mut bu);
        basis(&self.knots_v, q, sv, v, &mut bv);
        let (i0, j0) = (su - p, sv - q);
        let mut r = Vec::with_capacity((p + 1) * (q + 1));
        let mut sum = 0.0;
        for (a, nu_a) in bu.iter().enumerate().take(p + 1) {
            for (b, nv_b) in bv.iter().enumerate().take(q + 1) {
                let w = nu_a * nv_b * self.weight(i0 + a, j0 + b);
                r.push(w);
                sum += w;
            }
        }
        for x in &mut r {
            *x /= sum;
        }
        (i0, j0, r)
    }

    /// S(u, v) (clamped into the domain).
    pub fn point(&self, u: f64, v: f64) -> [f64; 3] {
        let ([u0, u1], [v0, v1]) = self.domain();
        let (u, v) = (u.clamp(u0, u1), v.clamp(v0, v1));
        let (i0, j0, r) = self.rational_basis(u, v);
        let q = self.degree_v;
        let mut s = [0.0; 3];
        for (k, w) in r.iter().enumerate() {
            let (a, b) = (k / (q + 1), k % (q + 1));
            let pt = self.points[i0 + a][j0 + b];
            for c in 0..3 {
                s[c] += w * pt[c];
            }
        }
        s
    }

    /// z of the surface above world (x, y): solves S_xy(u, v) = (x, y) by Newton from the
    /// inverse of the corner net's bilinear map; `None` where (x, y) is outside the footprint.
    pub fn height_at(&self, x: f64, y: f64) -> Option<f64> {
        let ([u0, u1], [v0, v1]) = self.domain();
        let [nu, nv] = self.size();
        let c = |i: usize, j: usize| {
            let p = self.points[i][j];
            [p[0], p[1]]
        };
        let corners = [c(0, 0), c(nu - 1, 0), c(0, nv - 1), c(nu - 1, nv - 1)];
        let (s, t) = crate::crg::inverse_bilinear_unclamped(&corners, [x, y])?;
        let (mut u, mut v) = (u0 + s.clamp(0.0, 1.0) * (u1 - u0), v0 + t.clamp(0.0, 1.0) * (v1 - v0));
        let scale = (u1 - u0).max(v1 - v0);
        for _ in 0..30 {
            let h = 1e-6 * scale;
            let p = self.point(u, v);
            let (fx, fy) = (p[0] - x, p[1] - y);
            let du = if u + h <= u1 { h } else { -h };
            let dv = if v + h <= v1 { h } else { -h };
            let pu = self.point(u + du, v);
            let pv = self.point(u, v + dv);
            let (a, b, cc, d) = ((pu[0] - p[0]) / du, (pv[0] - p[0]) / dv, (pu[1] - p[1]) / du, (pv[1] - p[1]) / dv);
            let det = a * d - b * cc;
            if det.abs() < 1e-300 {
                return None;
            }
            let (su, sv) = ((d * fx - b * fy) / det, (a * fy - cc * fx) / det);
            u = (u - su).clamp(u0, u1);
            v = (v - sv).clamp(v0, v1);
            if su.abs() + sv.abs() < 1e-14 * scale {
                break;
            }
        }
        let p = self.point(u, v);
        let size = (corners[3][0] - corners[0][0]).abs() + (corners[3][1] - corners[0][1]).abs();
        ((p[0] - x).abs() + (p[1] - y).abs() <= 1e-9 * size.max(1.0)).then_some(p[2])
    }
}

/// ISO 8608 class: Gd(n0) at n0 = 0.1 cycles/m, m³ (the class's geometric mean).
pub fn iso8608_gd0(class: char) -> Option<f64> {
    let k = "ABCDEFGH".find(class.to_ascii_uppercase())?;
    Some(16e-6 * 4f64.powi(k as i32))
}

/// The reference spatial frequency of ISO 8608, cycles/m.
pub const ISO8608_N0: f64 = 0.1;

/// A periodic random height field, bilinear between samples.
#[derive(Debug, Clone, PartialEq)]
pub struct RoughnessField {
    /// Samples per period along each axis.
    pub n: usize,
    pub sample_m: f64,
    /// Heights, row-major (y major), m.
    pub heights_m: Vec<f64>,
}

impl RoughnessField {
    /// Random-phase synthesis of ISO 8608 class roughness. The amplitude of each Fourier mode
    /// is fixed by the PSD (only phases are random, from `seed`), spread over the modes of each
    /// x frequency in proportion to an isotropic spectrum |k|^−(w+1), so that the mean
    /// displacement PSD of x profiles is Gd(n) = Gd(n0)(n/n0)^−w at every n = k/period.
    pub fn iso8608(
        class: char,
        seed: u64,
        period_m: f64,
        sample_m: f64,
        waviness: f64,
    ) -> Result<RoughnessField, RoughnessError> {
        let gd0 = iso8608_gd0(class).ok_or(RoughnessError::Class(class))?;
        if !(sample_m.is_finite() && sample_m > 0.0 && period_m.is_finite() && period_m >= 4.0 * sample_m) {
            return Err(RoughnessError::Sampling { period_m, sample_m });
        }
        if !(waviness.is_finite() && (1.0..=4.0).contains(&waviness)) {
            return Err(RoughnessError::Waviness(waviness));
        }
        let n = (period_m / sample_m).round() as usize;
        if n > 4096 {
            return Err(RoughnessError::TooManySamples(n));
        }
        let period = n as f64 * sample_m;
        let dn = 1.0 / period;
        let half = n / 2;
        let signed = |k: usize| if k <= half { k as f64 } else { k as f64 - n as f64 };
        let shape = |kx: f64, ky: f64| (kx * kx + ky * ky).powf(-(waviness + 1.0) / 2.0);
        let mut spec = vec![rustfft::num_complex::Complex::new(0.0, 0.0); n * n];
        let mut state = seed ^ 0x9e37_79b9_7f4a_7c15;
        let mut rand = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        // Power of one x frequency, per row profile: Gd(n)·Δn shared by ±kx (one-sided PSD).
        let gd = |f: f64| gd0 * (f / ISO8608_N0).powf(-waviness);
        // Σ over the other axis of the shape, per frequency index (the shape is symmetric).
        let norms: Vec<f64> = (0..n).map(|a| (0..n).map(|b| shape(signed(a), signed(b))).sum()).collect();
        for kyi in 0..n {
            for kxi in 0..n {
                let (kx, ky) = (signed(kxi), signed(kyi));
                if kx == 0.0 && ky == 0.0 {
                    continue;
                }
                // Each mode and its mirror are set together (Hermitian symmetry: a real field).
                let (mx, my) = ((n - kxi) % n, (n - kyi) % n);
                if (my, mx) < (kyi, kxi) {
                    continue;
                }
                let (power, share) = if kx != 0.0 {
                    (gd(kx.abs() * dn) * dn / 2.0, shape(kx, ky) / norms[kxi])
                } else {
                    // The kx = 0 line carries no x variation; give it the y-profile equivalent.
                    (gd(ky.abs() * dn) * dn / 2.0, shape(kx, ky) / norms[kyi])
                };
                let amp = (power * share).sqrt();
                let phase = std::f64::consts::TAU * rand();
                let c = rustfft::num_complex::Complex::from_polar(amp, phase);
                if (mx, my) == (kxi, kyi) {
                    // Nyquist self-mirrors: real.
                    spec[kyi * n + kxi] = rustfft::num_complex::Complex::new(amp * phase.cos() * std::f64::consts::SQRT_2, 0.0);
                } else {
                    spec[kyi * n + kxi] = c;
                    spec[my * n + mx] = c.conj();
                }
            }
        }
        // 2-D inverse DFT: rows then columns.
        let mut planner = rustfft::FftPlanner::<f64>::new();
        let fft = planner.plan_fft_inverse(n);
        for row in spec.chunks_mut(n) {
            fft.process(row);
        }
        let mut col = vec![rustfft::num_complex::Complex::new(0.0, 0.0); n];
        for i in 0..n {
            for j in 0..n {
                col[j] = spec[j * n + i];
            }
            fft.process(&mut col);
            for j in 0..n {
                spec[j * n + i] = col[j];
            }
        }
        Ok(RoughnessField { n, sample_m, heights_m: spec.iter().map(|c| c.re).collect() })
    }

    /// Height at (x, y), bilinear between samples, periodic.
    pub fn height(&self, x: f64, y: f64) -> f64 {
        let n = self.n;
        let (gx, gy) = (x / self.sample_m, y / self.sample_m);
        let (fx, fy) = (gx.floor(), gy.floor());
        let (wx, wy) = (gx - fx, gy - fy);
        let i0 = (fx as i64).rem_euclid(n as i64) as usize;
        let j0 = (fy as i64).rem_euclid(n as i64) as usize;
        let (i1, j1) = ((i0 + 1) % n, (j0 + 1) % n);
        let h = |i: usize, j: usize| self.heights_m[j * n + i];
        h(i0, j0) * (1.0 - wx) * (1.0 - wy) + h(i1, j0) * wx * (1.0 - wy) + h(i0, j1) * (1.0 - wx) * wy + h(i1, j1) * wx * wy
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lcg(seed: &mut u64) -> f64 {
        *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (*seed >> 11) as f64 / (1u64 << 53) as f64
    }

    #[test]
    fn bilinear_patch_is_reproduced() {
        let p = [[0.1, -0.2, 0.3], [2.0, 0.1, -0.5], [0.3, 1.7, 1.1], [2.2, 2.1, 0.4]];
        let s = NurbsSurface {
            degree_u: 1,
            degree_v: 1,
            knots_u: vec![0.0, 0.0, 1.0, 1.0],
            knots_v: vec![0.0, 0.0, 1.0, 1.0],
            points: vec![vec![p[0], p[2]], vec![p[1], p[3]]],
            weights: vec![],
        };
        s.check().unwrap();
        let mut seed = 7;
        for _ in 0..200 {
            let (u, v) = (lcg(&mut seed), lcg(&mut seed));
            let got = s.point(u, v);
            for c in 0..3 {
                let want = (1.0 - u) * (1.0 - v) * p[0][c] + u * (1.0 - v) * p[1][c] + (1.0 - u) * v * p[2][c] + u * v * p[3][c];
                assert!((got[c] - want).abs() < 1e-12, "{got:?}");
            }
            // And through the (x, y) → z inversion.
            let z = s.height_at(got[0], got[1]).unwrap();
            assert!((z - got[2]).abs() < 1e-9);
        }
    }

    /// z = x² + y² on [0, 2]² as a degree-2 Bézier patch: x = 2u, y = 2v, and u² has the
    /// Bernstein coefficients (0, 0, 1).
    fn paraboloid() -> NurbsSurface {
        let a = [0.0, 0.0, 4.0];
        let points = (0..3).map(|i| (0..3).map(|j| [i as f64, j as f64, a[i] + a[j]]).collect()).collect();
        NurbsSurface {
            degree_u: 2,
            degree_v: 2,
            knots_u: vec![0.0, 0.0, 0.0, 1.0, 1.0, 1.0],
            knots_v: vec![0.0, 0.0, 0.0, 1.0, 1.0, 1.0],
            points,
            weights: vec![vec![1.0; 3]; 3],
        }
    }

    #[test]
    fn degree_two_patch_is_a_paraboloid() {
        let s = paraboloid();
        s.check().unwrap();
        let mut seed = 11;
        for _ in 0..300 {
            let (x, y) = (2.0 * lcg(&mut seed), 2.0 * lcg(&mut seed));
            let z = s.height_at(x, y).unwrap();
            assert!((z - (x * x + y * y)).abs() < 1e-9, "z({x}, {y}) = {z}");
        }
        assert_eq!(s.height_at(2.5, 1.0), None);
        assert_eq!(s.height_at(1.0, -0.1), None);
    }

    #[test]
    fn weights_make_an_exact_circle_and_the_basis_sums_to_one() {
        // A quarter cylinder of radius 1: the rational quadratic with weights 1, √½, 1.
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let s = NurbsSurface {
            degree_u: 2,
            degree_v: 1,
            knots_u: vec![0.0, 0.0, 0.0, 1.0, 1.0, 1.0],
            knots_v: vec![0.0, 0.0, 1.0, 1.0],
            points: vec![
                vec![[1.0, 0.0, 0.0], [1.0, 0.0, 1.0]],
                vec![[1.0, 1.0, 0.0], [1.0, 1.0, 1.0]],
                vec![[0.0, 1.0, 0.0], [0.0, 1.0, 1.0]],
            ],
            weights: vec![vec![1.0, 1.0], vec![h, h], vec![1.0, 1.0]],
        };
        s.check().unwrap();
        let mut seed = 3;
        for _ in 0..100 {
            let (u, v) = (lcg(&mut seed), lcg(&mut seed));
            let p = s.point(u, v);
            assert!((p[0].hypot(p[1]) - 1.0).abs() < 1e-12 && (p[2] - v).abs() < 1e-12);
        }
        // Partition of unity on a non-uniform, partly repeated knot vector.
        let mut w = NurbsSurface {
            degree_u: 3,
            degree_v: 2,
            knots_u: vec![0.0, 0.0, 0.0, 0.0, 0.3, 0.3, 0.7, 1.0, 1.0, 1.0, 1.0],
            knots_v: vec![-1.0, -1.0, -1.0, 0.2, 0.5, 2.0, 2.0, 2.0],
            points: vec![vec![[0.0; 3]; 5]; 7],
            weights: vec![],
        };
        w.weights = (0..7).map(|i| (0..5).map(|j| 0.5 + ((i * 5 + j) % 7) as f64 * 0.3).collect()).collect();
        w.check().unwrap();
        for _ in 0..500 {
            let (u, v) = (lcg(&mut seed), -1.0 + 3.0 * lcg(&mut seed));
            let (_, _, r) = w.rational_basis(u, v);
            assert!((r.iter().sum::<f64>() - 1.0).abs() < 1e-13);
            assert!(r.iter().all(|x| *x >= 0.0));
            let mut b = [0.0; 16];
            let span = find_span(&w.knots_u, 3, 7, u);
            basis(&w.knots_u, 3, span, u, &mut b);
            assert!((b[..4].iter().sum::<f64>() - 1.0).abs() < 1e-13);
        }
    }

    #[test]
    fn bad_nurbs_are_named() {
        let mut s = paraboloid();
        s.knots_u = vec![0.0, 0.0, 1.0, 1.0];
        let err = s.check().unwrap_err();
        assert_eq!(err, NurbsError::KnotCount { axis: 'u', got: 4, points: 3, degree: 2 });
        assert_eq!(err.to_string(), "knots_u has 4 values: 3 points of degree 2 need 6");
        let mut s = paraboloid();
        s.weights[1][1] = 0.0;
        assert_eq!(s.check().unwrap_err(), NurbsError::BadWeight);
        let mut s = paraboloid();
        s.knots_v[4] = 0.5;
        assert_eq!(s.check().unwrap_err(), NurbsError::KnotOrder { axis: 'v' });
        let mut s = paraboloid();
        s.points[2].pop();
        assert!(matches!(s.check().unwrap_err(), NurbsError::Ragged { row: 2, .. }));
        let dir = std::env::temp_dir().join(format!("vti-nurbs-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("p.toml");
        std::fs::write(&f, toml::to_string(&paraboloid()).unwrap()).unwrap();
        assert_eq!(NurbsSurface::read(&f).unwrap(), paraboloid());
        std::fs::write(&f, "degree_u = 2\n").unwrap();
        // Not a surface: named by file, the parser's own error (its line) kept as the source.
        let err = NurbsSurface::read(&f).unwrap_err();
        assert!(matches!(&err, DetailError::Parse { path, .. } if path == &f), "{err}");
        let DetailError::Parse { cause, .. } = &err else { unreachable!() };
        assert!(cause.get::<toml::de::Error>().is_some(), "{cause}");
        assert!(err.to_string().contains("missing field"), "{err}");
        // Not there: the I/O error is the source.
        let err = NurbsSurface::read(&dir.join("missing.toml")).unwrap_err();
        let DetailError::Read { cause, .. } = &err else { panic!("{err}") };
        assert_eq!(cause.get::<std::io::Error>().map(|e| e.kind()), Some(std::io::ErrorKind::NotFound));
        assert!(err.to_string().contains("missing.toml: cannot read: "), "{err}");
    }

    /// Mean one-sided periodogram of the field's profiles along x (`along_x`) or y, per
    /// frequency index k = 1 … n/2 − 1: an estimate independent of how the field was made.
    fn profile_psd(f: &RoughnessField, along_x: bool) -> Vec<f64> {
        let n = f.n;
        let mut planner = rustfft::FftPlanner::<f64>::new();
        let fft = planner.plan_fft_forward(n);
        let mut acc = vec![0.0; n / 2];
        let mut buf = vec![rustfft::num_complex::Complex::new(0.0, 0.0); n];
        for line in 0..n {
            for (k, b) in buf.iter_mut().enumerate() {
                let (i, j) = if along_x { (k, line) } else { (line, k) };
                *b = rustfft::num_complex::Complex::new(f.heights_m[j * n + i], 0.0);
            }
            fft.process(&mut buf);
            let length = n as f64 * f.sample_m;
            for (k, a) in acc.iter_mut().enumerate().skip(1) {
                // One-sided PSD: 2|X_k|²·Δx² / L.
                *a += 2.0 * buf[k].norm_sqr() * f.sample_m * f.sample_m / length / n as f64;
            }
        }
        acc
    }

    #[test]
    fn iso8608_class_psd_is_matched() {
        let f = RoughnessField::iso8608('C', 42, 25.6, 0.1, 2.0).unwrap();
        let dn = 1.0 / 25.6;
        let gd = |n: f64| iso8608_gd0('C').unwrap() * (n / ISO8608_N0).powi(-2);
        // Octave bands from 0.078 to 5 cycles/m.
        let (px, py) = (profile_psd(&f, true), profile_psd(&f, false));
        let mut k0 = 2;
        let mut worst = (0.0f64, 0.0f64);
        while 2 * k0 <= f.n / 2 {
            let band = k0..2 * k0;
            let want: f64 = band.clone().map(|k| gd(k as f64 * dn)).sum();
            let (gx, gy): (f64, f64) = (band.clone().map(|k| px[k]).sum(), band.map(|k| py[k]).sum());
            worst = (worst.0.max((gx / want - 1.0).abs()), worst.1.max((gy / want - 1.0).abs()));
            k0 *= 2;
        }
        eprintln!("ISO 8608 C: octave-band PSD deviation x {:.2e}, y {:.3}", worst.0, worst.1);
        // x profiles: the synthesis fixes each frequency's power, so only rounding remains.
        assert!(worst.0 < 1e-9, "x profiles deviate by {:.3}", worst.0);
        // y profiles: the isotropic shape spreads power slightly differently (stated: 25 %).
        assert!(worst.1 < 0.25, "y profiles deviate by {:.3}", worst.1);
        // The class read back: Gd(n0) from a least-squares fit of log Gd over 0.078–2.83 /m.
        let (mut sx, mut sy, mut m) = (0.0, 0.0, 0.0);
        for (k, p) in px.iter().enumerate().skip(2) {
            let n = k as f64 * dn;
            if n > 2.83 {
                break;
            }
            // With w = 2 fixed: log Gd(n0) = mean of log(G(n)·(n/n0)²).
            sx += (p * (n / ISO8608_N0).powi(2)).ln();
            sy += 1.0;
            m += 1.0;
        }
        let gd0 = (sx / sy).exp();
        assert!(m > 50.0);
        // Class C lies between the geometric limits 128e-6 and 512e-6 m³.
        eprintln!("fitted Gd(n0) = {gd0:e} m³ (class C: 256e-6)");
        assert!((128e-6..512e-6).contains(&gd0), "fitted Gd(n0) = {gd0:e}");
        // Real, periodic, zero mean.
        let mean = f.heights_m.iter().sum::<f64>() / f.heights_m.len() as f64;
        assert!(mean.abs() < 1e-12);
        assert!((f.height(0.05, 0.0) - f.height(25.65, 25.6)).abs() < 1e-12);
        let rough_d = RoughnessField::iso8608('D', 42, 25.6, 0.1, 2.0).unwrap();
        let rms = |f: &RoughnessField| (f.heights_m.iter().map(|h| h * h).sum::<f64>() / f.heights_m.len() as f64).sqrt();
        // One class up is four times the PSD: twice the RMS.
        assert!((rms(&rough_d) / rms(&f) - 2.0).abs() < 1e-9);
        let err = RoughnessField::iso8608('J', 0, 25.6, 0.1, 2.0).unwrap_err();
        assert_eq!(err, RoughnessError::Class('J'));
        assert!(err.to_string().contains("class `J`"));
    }
}
