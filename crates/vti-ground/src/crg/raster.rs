//! Rasterising a CRG road: each quad's bilinear map inverted at the raster's cell centres,
//! and an outer ring of cells that continues the boundary quads past the road's edges.

use super::CrgRoad;
use crate::heightmap::{Budget, Heightmap, MAX_CELLS};

/// Whether the raster's outer ring takes a cell centre at parameters (s, t) of a boundary quad:
/// within `reach` (in s, in t) past the quad, and past at least one of its edges that is the
/// road's own (`road_edge`: s = 0, s = 1, t = 0, t = 1). Past an edge shared with the next quad
/// it may be too (the quads' continuations do not tile exactly), but never past shared edges
/// alone, so holes in the data stay holes.
fn ring_accepts(s: f64, t: f64, road_edge: [bool; 4], reach: [f64; 2]) -> bool {
    // 0: inside; 1: past the road's edge; 2: past a shared edge; None: too far.
    let side = |q: f64, low: bool, high: bool, reach: f64| match q {
        q if (0.0..=1.0).contains(&q) => Some(0),
        q if q < 0.0 && q >= -reach => Some(if low { 1 } else { 2 }),
        q if q > 1.0 && q <= 1.0 + reach => Some(if high { 1 } else { 2 }),
        _ => None,
    };
    match (side(s, road_edge[0], road_edge[1], reach[0]), side(t, road_edge[2], road_edge[3], reach[1])) {
        (Some(a), Some(b)) => a == 1 || b == 1,
        _ => false,
    }
}

/// How far outside the road, in raster cells, the raster's outer ring of cell centres reaches.
pub(crate) const RING_CELLS: f64 = 1.5;

impl CrgRoad {
    /// Rasterises the road onto a grid of `cell_m` cells covering it. Each cell centre takes
    /// the elevation of the quad it falls in (inverse bilinear map), the highest where quads
    /// overlap; centres up to `RING_CELLS` cells outside the road take the boundary quads'
    /// continuation; the rest is NaN.
    pub fn to_heightmap(&self, cell_m: f64, budget: Budget) -> Result<Heightmap, String> {
        if !(cell_m.is_finite() && cell_m > 0.0) {
            return Err(format!("raster cell {cell_m} m must be > 0"));
        }
        let r = self.reference_xy();
        let m = CrgRoad::quad_directions(&r);
        let (nu, nv) = (self.nu(), self.v_m.len());
        // Corner `end` (0 start, 1 end) of quad i on long section j.
        let p = |i: usize, end: usize, j: usize| {
            [r[i + end][0] + self.v_m[j] * m[i][end][0], r[i + end][1] + self.v_m[j] * m[i][end][1]]
        };
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for i in 0..nu - 1 {
            for (end, j) in [(0, 0), (0, nv - 1), (1, 0), (1, nv - 1)] {
                let q = p(i, end, j);
                for a in 0..2 {
                    lo[a] = lo[a].min(q[a]);
                    hi[a] = hi[a].max(q[a]);
                }
            }
        }
        // Two cells of margin all round for the outer ring (below).
        let corner = [((lo[0] / cell_m).floor() - 2.0) * cell_m, ((lo[1] / cell_m).floor() - 2.0) * cell_m];
        let size = [((hi[0] - corner[0]) / cell_m).ceil() as usize + 3, ((hi[1] - corner[1]) / cell_m).ceil() as usize + 3];
        if size[0].saturating_mul(size[1]) > MAX_CELLS {
            return Err(format!("a {} × {} raster at {cell_m} m is too large", size[0], size[1]));
        }
        budget
            .check(|| format!("the road's {} × {} raster at {cell_m} m", size[0], size[1]), (size[0] * size[1]) as u128, 8)
            .map_err(|e| e.to_string())?;
        let mut heights = vec![f64::NAN; size[0] * size[1]];
        // Two passes: the cell centres inside a quad, then the outer ring — centres up to one
        // cell outside the road take the boundary quad's bilinear continued past its edge, so
        // the heightmap's interpolation between cell centres reaches the road's edges (instead
        // of losing the last half cell at the far edges and holding flat at the near ones).
        for ring in [false, true] {
            for i in 0..nu - 1 {
                for j in 0..nv - 1 {
                    let outside = [i == 0, i == nu - 2, j == 0, j == nv - 2];
                    if ring && !outside.contains(&true) {
                        continue;
                    }
                    let c = [p(i, 0, j), p(i, 1, j), p(i, 0, j + 1), p(i, 1, j + 1)];
                    if !self.quad_z(i, j, 0.5, 0.5).is_finite() {
                        continue;
                    }
                    // A point on the edge needs the four cell centres around it: up to √2 cells
                    // away across an edge at 45°.
                    let margin = if ring { RING_CELLS * cell_m } else { 0.0 };
                    let (mut qlo, mut qhi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
                    for q in &c {
                        for a in 0..2 {
                            qlo[a] = qlo[a].min(q[a] - margin);
                            qhi[a] = qhi[a].max(q[a] + margin);
                        }
                    }
                    let range = |a: usize| {
                        let g0 = ((qlo[a] - corner[a]) / cell_m - 0.5).ceil().max(0.0) as usize;
                        let g1 = (((qhi[a] - corner[a]) / cell_m - 0.5).floor().max(-1.0) + 1.0) as usize;
                        g0..g1.min(size[a])
                    };
                    // How far past an edge, in the quad's parameters, the ring reaches.
                    let len = |a: [f64; 2], b: [f64; 2]| (b[0] - a[0]).hypot(b[1] - a[1]).max(1e-12);
                    let reach = RING_CELLS * cell_m;
                    let (reach_s, reach_t) =
                        (reach / len(c[0], c[1]).min(len(c[2], c[3])), reach / len(c[0], c[2]).min(len(c[1], c[3])));
                    for gy in range(1) {
                        for gx in range(0) {
                            let h = &mut heights[gy * size[0] + gx];
                            if ring && !h.is_nan() {
                                continue;
                            }
                            let x = [corner[0] + (gx as f64 + 0.5) * cell_m, corner[1] + (gy as f64 + 0.5) * cell_m];
                            let st = if ring {
                                inverse_bilinear_unclamped(&c, x)
                                    .filter(|&(s, t)| ring_accepts(s, t, outside, [reach_s, reach_t]))
                            } else {
                                inverse_bilinear(&c, x)
                            };
                            if let Some((s, t)) = st {
                                let z = self.quad_z(i, j, s, t);
                                if h.is_nan() || z > *h {
                                    *h = z;
                                }
                            }
                        }
                    }
                }
            }
        }
        Ok(Heightmap { corner_m: corner, cell_m, size, heights_m: heights })
    }
}

/// (s, t) ∈ [0, 1]² with bilinear(c, s, t) = x, for a quad c = [p00, p10, p01, p11]; `None`
/// outside the quad.
pub fn inverse_bilinear(c: &[[f64; 2]; 4], x: [f64; 2]) -> Option<(f64, f64)> {
    let (s, t) = inverse_bilinear_unclamped(c, x)?;
    const EPS: f64 = 1e-9;
    ((-EPS..=1.0 + EPS).contains(&s) && (-EPS..=1.0 + EPS).contains(&t)).then_some((s.clamp(0.0, 1.0), t.clamp(0.0, 1.0)))
}

/// The (s, t), inside the quad or not, whose bilinear image is x: Newton from the centre (the
/// quads met here are near-parallelograms, so it converges in a few steps); `None` for a
/// degenerate quad.
pub fn inverse_bilinear_unclamped(c: &[[f64; 2]; 4], x: [f64; 2]) -> Option<(f64, f64)> {
    let (mut s, mut t) = (0.5, 0.5);
    let scale = (c[1][0] - c[0][0]).abs() + (c[1][1] - c[0][1]).abs() + (c[2][0] - c[0][0]).abs() + (c[2][1] - c[0][1]).abs();
    for _ in 0..20 {
        let f = |a: usize| {
            (1.0 - s) * (1.0 - t) * c[0][a] + s * (1.0 - t) * c[1][a] + (1.0 - s) * t * c[2][a] + s * t * c[3][a] - x[a]
        };
        let (fx, fy) = (f(0), f(1));
        let ds = |a: usize| (1.0 - t) * (c[1][a] - c[0][a]) + t * (c[3][a] - c[2][a]);
        let dt = |a: usize| (1.0 - s) * (c[2][a] - c[0][a]) + s * (c[3][a] - c[1][a]);
        let (a, b, cc, d) = (ds(0), dt(0), ds(1), dt(1));
        let det = a * d - b * cc;
        if det.is_nan() || det.abs() <= 1e-300 {
            return None;
        }
        let (step_s, step_t) = ((d * fx - b * fy) / det, (a * fy - cc * fx) / det);
        s -= step_s;
        t -= step_t;
        if !(s.is_finite() && t.is_finite()) {
            return None;
        }
        if step_s.abs() + step_t.abs() < 1e-13 && fx.abs() + fy.abs() < 1e-12 * scale.max(1.0) {
            break;
        }
    }
    Some((s, t))
}
