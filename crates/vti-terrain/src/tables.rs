//! Precomputed influence tables: the stress per unit surface traction that a loaded cell puts
//! on an element, per layer and horizontal cell offset, cell-integrated exactly
//! (vti_soil::influence). The kernel depends only on the offset and the depth, so one table
//! serves every column; mirror symmetry lets it store one quadrant.
//!
//! An entry holds the normal kernel (6 components) and the tangential-x kernel G₀ (6); for a
//! traction at any heading, a second set of entries after all of them holds the angular
//! harmonics A_k = a_k C_k, k = 3, 5, …, 2H − 1 (6 each; docs/PHYSICS.md §2.5), so a step with
//! every traction on an axis reads only the first set. The y kernel and the harmonics' sine
//! partners are the transposes of G₀ and A_k, read at the exchanged offset.

use rayon::prelude::*;
use vti_soil::CellIntegrator;

/// Components of the normal and tangential-x kernels at the start of every entry.
pub const ENTRY: usize = 12;

/// Largest number of heading harmonics (`terrain.heading_harmonics`).
pub const MAX_HARMONICS: usize = 8;

/// Sign flips of the tensor components (xx, yy, zz, xy, xz, yz) when the x offset is mirrored,
/// for the normal then the tangential-x kernel (the harmonics flip as the x kernel does: cos kφ
/// is odd about φ = π/2 for odd k, even about φ = 0); and when the y offset is mirrored.
pub const MIRROR_X: [f32; ENTRY] = [1., 1., 1., -1., -1., 1., -1., -1., -1., 1., 1., -1.];
/// See [`MIRROR_X`].
pub const MIRROR_Y: [f32; ENTRY] = [1., 1., 1., -1., 1., -1., 1., 1., 1., -1., 1., -1.];

/// Influence of one loaded cell on the elements of the columns around it, in one quadrant.
#[derive(Debug, Clone)]
pub struct InfluenceTables {
    reach: usize,
    layers: usize,
    /// Heading harmonics H (1: the x kernel and its transpose only).
    harmonics: usize,
    /// The base entries ([`ENTRY`] floats per offset and layer), then the harmonics'
    /// (6 (H − 1) per offset and layer).
    data: Vec<f32>,
}

impl InfluenceTables {
    /// Tables for `layers` elements of initial thickness `layer_m` under cells of side
    /// `spacing_m`, for offsets up to `reach` cells in x and y, with the x kernel only (H = 1).
    /// The field point of layer k is at the material depth of its centre, (k + ½)·`layer_m`.
    pub fn new(nu: f64, spacing_m: f64, layer_m: f64, layers: usize, reach: usize) -> Self {
        Self::with_layer_nus(&vec![nu; layers], spacing_m, layer_m, reach, 1)
    }

    /// As [`InfluenceTables::new`] with a concentration factor per layer (`nus.len()` layers)
    /// and up to `harmonics` heading harmonics (fewer where the series of every layer's ν ends
    /// sooner: ν = 3 needs 1, ν = 5 needs 2).
    pub fn with_layer_nus(nus: &[f64], spacing_m: f64, layer_m: f64, reach: usize, harmonics: usize) -> Self {
        let layers = nus.len();
        let harmonics = nus.iter().map(|&nu| harmonics_needed(nu, harmonics)).max().unwrap_or(1);
        let integrators: Vec<CellIntegrator> = nus.iter().map(|&nu| CellIntegrator::new(nu)).collect();
        let coefficients: Vec<Vec<f64>> =
            nus.iter().map(|&nu| vti_soil::stress::tangential_harmonic_coefficients(nu, harmonics)).collect();
        let (side, hs) = (reach + 1, 6 * (harmonics - 1));
        let mut data = vec![0.0f32; side * side * layers * (ENTRY + hs)];
        let (base, harm) = data.split_at_mut(side * side * layers * ENTRY);
        base.par_chunks_mut(layers * ENTRY).enumerate().for_each(|(offset, chunk)| {
            let (di, dj) = (offset / side, offset % side);
            // The load cell sits at −offset from the field point.
            let (cu, cv) = (-(di as f64) * spacing_m, -(dj as f64) * spacing_m);
            for k in 0..layers {
                let z = (k as f64 + 0.5) * layer_m;
                let inf = integrators[k].square(cu, cv, spacing_m, z);
                let e = &mut chunk[k * ENTRY..(k + 1) * ENTRY];
                for (c, v) in inf[0].to_array().iter().chain(inf[1].to_array().iter()).enumerate() {
                    e[c] = *v as f32;
                }
            }
        });
        if hs > 0 {
            harm.par_chunks_mut(layers * hs).enumerate().for_each(|(offset, chunk)| {
                let (di, dj) = (offset / side, offset % side);
                let (cu, cv) = (-(di as f64) * spacing_m, -(dj as f64) * spacing_m);
                for k in 0..layers {
                    let z = (k as f64 + 0.5) * layer_m;
                    let h = integrators[k].square_harmonics(cu, cv, spacing_m, z, harmonics - 1);
                    for (m, s) in h.iter().enumerate() {
                        let a = coefficients[k][m + 1];
                        for (c, v) in s.to_array().iter().enumerate() {
                            chunk[k * hs + 6 * m + c] = (a * v) as f32;
                        }
                    }
                }
            });
        }
        InfluenceTables { reach, layers, harmonics, data }
    }

    /// Heading harmonics H the tables hold (1: the x kernel and its transpose only).
    pub fn harmonics(&self) -> usize {
        self.harmonics
    }

    /// Floats per (offset, layer) entry of the harmonics: 6 (H − 1).
    pub fn harmonic_stride(&self) -> usize {
        6 * (self.harmonics - 1)
    }

    /// Largest offset (in cells) the tables cover; loads farther away are cut off.
    pub fn reach(&self) -> usize {
        self.reach
    }

    /// Layers per entry.
    pub fn layers(&self) -> usize {
        self.layers
    }

    /// The `layers × ENTRY` block for offset (|di|, |dj|), both ≤ reach.
    #[inline]
    pub fn block(&self, adi: usize, adj: usize) -> &[f32] {
        let start = (adi * (self.reach + 1) + adj) * self.layers * ENTRY;
        &self.data[start..start + self.layers * ENTRY]
    }

    /// The harmonics' `layers × harmonic_stride()` block for offset (|di|, |dj|): harmonic
    /// k = 2h + 1 of layer l at `l·harmonic_stride() + 6 (h − 1)`. Empty for H = 1.
    #[inline]
    pub fn harmonic_block(&self, adi: usize, adj: usize) -> &[f32] {
        let side = self.reach + 1;
        let n = self.layers * self.harmonic_stride();
        let start = side * side * self.layers * ENTRY + (adi * side + adj) * n;
        &self.data[start..start + n]
    }

    /// All base entries, offset-major then layer then component, then all harmonic entries in
    /// the same order (for uploading to a GPU).
    pub fn raw(&self) -> &[f32] {
        &self.data
    }
}

/// The heading harmonics a concentration factor needs, at most `harmonics`: the series of
/// |cos ψ|^(ν−2) sign(cos ψ) ends at k = ν − 2 where ν − 2 is an odd integer.
pub fn harmonics_needed(nu: f64, harmonics: usize) -> usize {
    let p = nu - 2.0;
    let harmonics = harmonics.max(1);
    if p.fract() == 0.0 && p >= 1.0 && (p as i64) % 2 == 1 {
        harmonics.min((p as usize).div_ceil(2))
    } else {
        harmonics
    }
}

/// Sign factors of the 12 components for a signed offset (the harmonics take the
/// tangential-x ones, 6..12).
#[inline]
pub fn signs(di: i64, dj: i64) -> [f32; ENTRY] {
    let mut s = [1.0f32; ENTRY];
    if di < 0 {
        for (a, b) in s.iter_mut().zip(MIRROR_X) {
            *a *= b;
        }
    }
    if dj < 0 {
        for (a, b) in s.iter_mut().zip(MIRROR_Y) {
            *a *= b;
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn mirrored_lookups_equal_direct_integration() {
        let t = InfluenceTables::with_layer_nus(&[4.0; 3], 0.0254, 0.0254, 4, 3);
        assert_eq!((t.harmonics(), t.harmonic_stride()), (3, 12));
        let ci = CellIntegrator::new(4.0);
        let a = vti_soil::stress::tangential_harmonic_coefficients(4.0, 3);
        for &(di, dj) in &[(2i64, 1i64), (-2, 1), (2, -1), (-2, -3), (0, -2), (-1, 0)] {
            let s = signs(di, dj);
            let block = t.block(di.unsigned_abs() as usize, dj.unsigned_abs() as usize);
            for k in 0..3 {
                let z = (k as f64 + 0.5) * 0.0254;
                let (cu, cv) = (-(di as f64) * 0.0254, -(dj as f64) * 0.0254);
                let inf = ci.square(cu, cv, 0.0254, z);
                let harm = ci.square_harmonics(cu, cv, 0.0254, z, 2);
                let mut direct: Vec<f64> = inf[0].to_array().into_iter().chain(inf[1].to_array()).collect();
                for (m, h) in harm.iter().enumerate() {
                    direct.extend(h.to_array().map(|v| a[m + 1] * v));
                }
                let hb = t.harmonic_block(di.unsigned_abs() as usize, dj.unsigned_abs() as usize);
                for (c, want) in direct.iter().enumerate() {
                    // The harmonics mirror as the x kernel does.
                    let got = if c < ENTRY { block[k * ENTRY + c] * s[c] } else { hb[k * 12 + c - ENTRY] * s[6 + c % 6] };
                    assert_relative_eq!(got as f64, *want, max_relative = 1e-6, epsilon = 1e-12);
                }
            }
        }
    }

    #[test]
    fn odd_integer_nu_needs_fewer_harmonics() {
        assert_eq!([3.0, 5.0, 7.0, 4.0, 4.5, 2.0].map(|nu| harmonics_needed(nu, 4)), [1, 2, 3, 4, 4, 4]);
        assert_eq!(InfluenceTables::with_layer_nus(&[3.0, 5.0], 0.05, 0.05, 2, 4).harmonics(), 2);
    }
}
