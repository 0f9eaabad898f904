//! Precomputed influence tables: the stress per unit surface traction that a loaded cell puts
//! on an element, per layer and horizontal cell offset, cell-integrated exactly
//! (vti_soil::influence). The kernel depends only on the offset and the depth, so one table
//! serves every column; mirror symmetry lets it store one quadrant.

use rayon::prelude::*;
use vti_soil::CellIntegrator;

/// Components per table entry: 6 for the normal load, then 6 for the tangential-x load.
pub const ENTRY: usize = 12;

/// Sign flips of the tensor components (xx, yy, zz, xy, xz, yz) when the x offset is mirrored,
/// for the normal then the tangential-x kernel; and when the y offset is mirrored.
pub const MIRROR_X: [f32; ENTRY] = [1., 1., 1., -1., -1., 1., -1., -1., -1., 1., 1., -1.];
/// See [`MIRROR_X`].
pub const MIRROR_Y: [f32; ENTRY] = [1., 1., 1., -1., 1., -1., 1., 1., 1., -1., 1., -1.];

/// Influence of one loaded cell on the elements of the columns around it, in one quadrant.
#[derive(Debug, Clone)]
pub struct InfluenceTables {
    reach: usize,
    layers: usize,
    data: Vec<f32>,
}

impl InfluenceTables {
    /// Tables for `layers` elements of initial thickness `layer_m` under cells of side
    /// `spacing_m`, for offsets up to `reach` cells in x and y. The field point of layer k is at
    /// the material depth of its centre, (k + ½)·`layer_m`.
    pub fn new(nu: f64, spacing_m: f64, layer_m: f64, layers: usize, reach: usize) -> Self {
        Self::with_layer_nus(&vec![nu; layers], spacing_m, layer_m, reach)
    }

    /// As [`InfluenceTables::new`] with a concentration factor per layer (`nus.len()` layers).
    pub fn with_layer_nus(nus: &[f64], spacing_m: f64, layer_m: f64, reach: usize) -> Self {
        let layers = nus.len();
        let integrators: Vec<CellIntegrator> = nus.iter().map(|&nu| CellIntegrator::new(nu)).collect();
        let side = reach + 1;
        let mut data = vec![0.0f32; side * side * layers * ENTRY];
        data.par_chunks_mut(layers * ENTRY).enumerate().for_each(|(offset, chunk)| {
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
        InfluenceTables { reach, layers, data }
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

    /// All entries, offset-major then layer then component (for uploading to a GPU).
    pub fn raw(&self) -> &[f32] {
        &self.data
    }
}

/// Sign factors of the 12 components for a signed offset.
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
        let t = InfluenceTables::new(4.0, 0.0254, 0.0254, 3, 4);
        let ci = CellIntegrator::new(4.0);
        for &(di, dj) in &[(2i64, 1i64), (-2, 1), (2, -1), (-2, -3), (0, -2), (-1, 0)] {
            let s = signs(di, dj);
            let block = t.block(di.unsigned_abs() as usize, dj.unsigned_abs() as usize);
            for k in 0..3 {
                let z = (k as f64 + 0.5) * 0.0254;
                let inf = ci.square(-(di as f64) * 0.0254, -(dj as f64) * 0.0254, 0.0254, z);
                let direct: Vec<f64> = inf[0].to_array().into_iter().chain(inf[1].to_array()).collect();
                for c in 0..ENTRY {
                    let got = (block[k * ENTRY + c] * s[c]) as f64;
                    assert_relative_eq!(got, direct[c], max_relative = 1e-6, epsilon = 1e-12);
                }
            }
        }
    }
}
