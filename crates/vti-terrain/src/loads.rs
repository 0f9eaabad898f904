//! Contact forces and their distribution onto the surface grid.
//!
//! Each contact force is spread onto the four nearest column centres with bilinear
//! (cloud-in-cell) weights. The weights sum to one and reproduce the contact's position, so the
//! total force and its moment about any vertical axis are conserved exactly; within the outer
//! half cell the weights are clamped onto the edge columns.

use crate::terrain::Terrain;

/// A force the tire puts on the soil at a world position (world frame: x forward, y left,
/// z up). A tire pressing down gives `force_n[2] < 0`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ContactForce {
    /// World position of the contact point, m (only x and y place the load).
    pub position_m: [f64; 3],
    /// Force on the soil, N.
    pub force_n: [f64; 3],
}

/// The load on one surface cell, as tractions (Pa) over the cell.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoadedCell {
    /// Column indices.
    pub i: u32,
    pub j: u32,
    /// Normal traction into the soil, Pa (−F_z / A).
    pub normal_pa: f32,
    /// Tangential tractions along +x and +y, Pa.
    pub shear_x_pa: f32,
    pub shear_y_pa: f32,
}

/// Why a step refused its input. The terrain is untouched when a step returns an error.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StepError {
    /// A NaN or infinite position or force.
    #[error("contact {index}: non-finite {what} {value:?}")]
    NonFinite { index: usize, what: &'static str, value: [f64; 3] },
    /// A contact outside the terrain's extent.
    #[error("contact {index} at ({x:.4}, {y:.4}) m is outside the terrain [{x0:.4}, {x1:.4}] × [{y0:.4}, {y1:.4}] m")]
    Outside { index: usize, x: f64, y: f64, x0: f64, x1: f64, y0: f64, y1: f64 },
    /// A bad time step.
    #[error("time step dt_s = {0} must be finite and > 0")]
    BadTimeStep(f64),
    /// A tile of a tiled terrain could not be created or brought back from disk (the tile
    /// file and what is wrong with it, or the configuration that cannot make it).
    #[error(transparent)]
    Tile(crate::backend::Cause),
    /// The device refused the step (a buffer over its limits, a failed read-back); the state
    /// on the device is as it was before the step, or the backend is not to be used further.
    #[error("device: {0}")]
    Device(crate::backend::Cause),
}

impl StepError {
    /// Which of the backend's three kinds of failure this is.
    pub fn kind(&self) -> crate::backend::BackendErrorKind {
        use crate::backend::BackendErrorKind as K;
        match self {
            StepError::NonFinite { .. } | StepError::Outside { .. } | StepError::BadTimeStep(_) => K::Input,
            StepError::Tile(_) => K::Tile,
            StepError::Device(_) => K::Device,
        }
    }
}

/// Where a grid of columns lies: what loads need to know of a terrain (or of a tiled world).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridPlace {
    pub origin_m: [f64; 2],
    pub spacing_m: f64,
    pub columns: [usize; 2],
}

impl GridPlace {
    /// The grid of a terrain.
    pub fn of(terrain: &Terrain) -> GridPlace {
        let c = terrain.grid();
        GridPlace { origin_m: c.origin_m, spacing_m: c.spacing_m, columns: c.columns }
    }

    /// Fractional column coordinates of (x, y), or `None` outside the grid.
    #[inline]
    fn coords(&self, x: f64, y: f64) -> Option<(f64, f64)> {
        let [nx, ny] = self.columns;
        let (u, v) = ((x - self.origin_m[0]) / self.spacing_m, (y - self.origin_m[1]) / self.spacing_m);
        (u >= 0.0 && v >= 0.0 && u <= nx as f64 && v <= ny as f64).then_some((u, v))
    }

    /// The four columns a force at (x, y) is shared by, with their bilinear weights (clamped
    /// onto the edge columns in the outer half cell). `None` outside the grid.
    #[inline]
    fn shares(&self, x: f64, y: f64) -> Option<[(usize, usize, f64); 4]> {
        let (gu, gv) = self.coords(x, y)?;
        let (i0, i1, wx) = crate::stencil::axis(gu - 0.5, self.columns[0]);
        let (j0, j1, wy) = crate::stencil::axis(gv - 0.5, self.columns[1]);
        Some([(i0, j0, (1.0 - wx) * (1.0 - wy)), (i1, j0, wx * (1.0 - wy)), (i0, j1, (1.0 - wx) * wy), (i1, j1, wx * wy)])
    }
}

/// Checks contacts and the time step; on success returns nothing and changes nothing.
pub fn validate(terrain: &Terrain, contacts: &[ContactForce], dt_s: f64) -> Result<(), StepError> {
    validate_on(&GridPlace::of(terrain), contacts, dt_s)
}

/// [`validate`] against a grid's place.
pub fn validate_on(grid: &GridPlace, contacts: &[ContactForce], dt_s: f64) -> Result<(), StepError> {
    if !(dt_s.is_finite() && dt_s > 0.0) {
        return Err(StepError::BadTimeStep(dt_s));
    }
    let s = grid.spacing_m;
    let [nx, ny] = grid.columns;
    for (index, c) in contacts.iter().enumerate() {
        if c.position_m.iter().any(|v| !v.is_finite()) {
            return Err(StepError::NonFinite { index, what: "position_m", value: c.position_m });
        }
        if c.force_n.iter().any(|v| !v.is_finite()) {
            return Err(StepError::NonFinite { index, what: "force_n", value: c.force_n });
        }
        if grid.coords(c.position_m[0], c.position_m[1]).is_none() {
            let [x0, y0] = grid.origin_m;
            return Err(StepError::Outside {
                index,
                x: c.position_m[0],
                y: c.position_m[1],
                x0,
                x1: x0 + nx as f64 * s,
                y0,
                y1: y0 + ny as f64 * s,
            });
        }
    }
    Ok(())
}

/// Reusable buffers for distributing loads (no allocation per tick after the first).
#[derive(Debug, Default, Clone)]
pub struct LoadGrid {
    /// Forces per column (Fx, Fy, Fz), N; zero outside `touched`.
    force: Vec<[f64; 3]>,
    touched: Vec<u32>,
    /// (column, contact order, force share) of the sparse distribution.
    shares: Vec<(u64, u32, [f64; 3])>,
    /// Loaded cells of the last distribution, sorted by column index.
    pub cells: Vec<LoadedCell>,
}

impl LoadGrid {
    /// Distributes validated contacts onto the grid; `self.cells` lists the loaded cells in
    /// column order. Deterministic: each cell sums its shares in contact order. A contact off
    /// the grid (one [`validate`] refuses) carries no load.
    pub fn distribute(&mut self, terrain: &Terrain, contacts: &[ContactForce]) {
        let grid = GridPlace::of(terrain);
        let [nx, ny] = grid.columns;
        if self.force.len() != nx * ny {
            self.force = vec![[0.0; 3]; nx * ny];
        }
        self.touched.clear();
        self.cells.clear();
        for c in contacts {
            let Some(shares) = grid.shares(c.position_m[0], c.position_m[1]) else { continue };
            let f = c.force_n;
            for (i, j, w) in shares {
                if w == 0.0 {
                    continue;
                }
                let col = j * nx + i;
                let sum = &mut self.force[col];
                // A column's first share finds its force zero (every column outside `touched`
                // is): listing it then keeps the list near the loaded cells' count, not four
                // per contact, for the sort below. A sum that came back to exactly zero lists
                // it again, which the dedup removes.
                if sum[0] == 0.0 && sum[1] == 0.0 && sum[2] == 0.0 {
                    self.touched.push(col as u32);
                }
                sum[0] += w * f[0];
                sum[1] += w * f[1];
                sum[2] += w * f[2];
            }
        }
        self.touched.sort_unstable();
        self.touched.dedup();
        let area = grid.spacing_m * grid.spacing_m;
        for &col in &self.touched {
            let f = std::mem::replace(&mut self.force[col as usize], [0.0; 3]);
            push_cell(&mut self.cells, col as u64, nx, f, area);
        }
    }

    /// As [`LoadGrid::distribute`] for a grid too large for a per-column buffer (a tiled
    /// world): the shares are sorted instead, each column summing its shares in contact order,
    /// so the cells are bitwise those `distribute` gives.
    pub fn distribute_sparse(&mut self, grid: &GridPlace, contacts: &[ContactForce]) {
        let nx = grid.columns[0];
        self.shares.clear();
        self.cells.clear();
        for (n, c) in contacts.iter().enumerate() {
            for (i, j, w) in grid.shares(c.position_m[0], c.position_m[1]).into_iter().flatten() {
                if w != 0.0 {
                    self.shares.push(((j * nx + i) as u64, n as u32, [w * c.force_n[0], w * c.force_n[1], w * c.force_n[2]]));
                }
            }
        }
        // By column, then contact (an unstable sort on both keys: no buffer to allocate).
        self.shares.sort_unstable_by_key(|s| (s.0, s.1));
        let area = grid.spacing_m * grid.spacing_m;
        let mut k = 0;
        while k < self.shares.len() {
            let col = self.shares[k].0;
            let mut f = [0.0; 3];
            while k < self.shares.len() && self.shares[k].0 == col {
                for (fa, sa) in f.iter_mut().zip(self.shares[k].2) {
                    *fa += sa;
                }
                k += 1;
            }
            push_cell(&mut self.cells, col, nx, f, area);
        }
    }

    /// Total force of the distributed load (N) and its moment about the world origin's
    /// vertical axis through the grid (N·m): for checking conservation.
    pub fn totals(&self, terrain: &Terrain) -> ([f64; 3], [f64; 2]) {
        let area = terrain.spacing() * terrain.spacing();
        let (mut f, mut m) = ([0.0; 3], [0.0; 2]);
        for c in &self.cells {
            let (x, y) = terrain.column_centre(c.i as usize, c.j as usize);
            let fz = -(c.normal_pa as f64) * area;
            f[0] += c.shear_x_pa as f64 * area;
            f[1] += c.shear_y_pa as f64 * area;
            f[2] += fz;
            m[0] += fz * y;
            m[1] += fz * x;
        }
        (f, m)
    }
}

/// Appends column `col`'s load as tractions, unless it sums to nothing.
fn push_cell(cells: &mut Vec<LoadedCell>, col: u64, nx: usize, f: [f64; 3], area: f64) {
    if f.iter().all(|v| *v == 0.0) {
        return;
    }
    cells.push(LoadedCell {
        i: (col % nx as u64) as u32,
        j: (col / nx as u64) as u32,
        normal_pa: (-f[2] / area) as f32,
        shear_x_pa: (f[0] / area) as f32,
        shear_y_pa: (f[1] / area) as f32,
    });
}

/// A tyre's contact patch as point forces: `length_m` along x by `width_m` centred at
/// `centre`, a parabolic pressure in both directions carrying `load_n` into the soil and a
/// traction of `traction` × each point's normal force toward −x, on points about `pitch_m`
/// apart (the W4 wheel of `vti bench-world` and the tests that drive it).
pub fn parabolic_patch(
    centre: [f64; 2],
    length_m: f64,
    width_m: f64,
    load_n: f64,
    traction: f64,
    pitch_m: f64,
) -> Vec<ContactForce> {
    let n_u = (length_m / pitch_m).round().max(1.0) as usize;
    let n_w = (width_m / pitch_m).round().max(1.0) as usize;
    let mut weights = Vec::with_capacity(n_u * n_w);
    for a in 0..n_u {
        for b in 0..n_w {
            let u = (a as f64 + 0.5) / n_u as f64 * 2.0 - 1.0;
            let w = (b as f64 + 0.5) / n_w as f64 * 2.0 - 1.0;
            weights.push((u, w, (1.0 - u * u) * (1.0 - w * w)));
        }
    }
    let total: f64 = weights.iter().map(|w| w.2).sum();
    weights
        .iter()
        .map(|&(u, w, p)| {
            let f = load_n * p / total;
            ContactForce {
                position_m: [centre[0] + u * length_m / 2.0, centre[1] + w * width_m / 2.0, 0.0],
                force_n: [-traction * f, 0.0, -f],
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::TerrainGrid;
    use approx::assert_relative_eq;

    #[test]
    fn distribution_conserves_force_and_moment() {
        let t = crate::plain(TerrainGrid { columns: [10, 10], layers: 2, ..Default::default() }, |_, _| 0.0).unwrap();
        let contacts: Vec<ContactForce> = (0..17)
            .map(|k| {
                let a = k as f64 * 0.37;
                ContactForce {
                    position_m: [0.05 + 0.15 * a.sin().abs(), 0.04 + 0.16 * a.cos().abs(), 0.0],
                    force_n: [3.0 * a.cos(), -2.0, -100.0 - k as f64],
                }
            })
            .collect();
        validate(&t, &contacts, 0.05).unwrap();
        let mut g = LoadGrid::default();
        g.distribute(&t, &contacts);
        let (f, m) = g.totals(&t);
        let fz: f64 = contacts.iter().map(|c| c.force_n[2]).sum();
        let my: f64 = contacts.iter().map(|c| c.force_n[2] * c.position_m[1]).sum();
        let mx: f64 = contacts.iter().map(|c| c.force_n[2] * c.position_m[0]).sum();
        let fx: f64 = contacts.iter().map(|c| c.force_n[0]).sum();
        assert_relative_eq!(f[2], fz, max_relative = 1e-6);
        assert_relative_eq!(f[0], fx, max_relative = 1e-5, epsilon = 1e-4);
        assert_relative_eq!(m[0], my, max_relative = 1e-6);
        assert_relative_eq!(m[1], mx, max_relative = 1e-6);
        assert!(g.cells.windows(2).all(|w| (w[0].j, w[0].i) < (w[1].j, w[1].i)));
    }

    #[test]
    fn sparse_distribution_gives_the_dense_cells_bit_for_bit() {
        let t = crate::plain(TerrainGrid { columns: [12, 9], layers: 2, ..Default::default() }, |_, _| 0.0).unwrap();
        // Overlapping shares in several columns, zero-sum pairs, the edges.
        let contacts: Vec<ContactForce> = (0..40)
            .map(|k| {
                let a = k as f64 * 0.61;
                let f = if k % 7 == 3 { [0.0; 3] } else { [2.0 * a.sin(), a.cos(), -50.0 - k as f64] };
                ContactForce { position_m: [0.3 * (0.5 + 0.5 * a.sin()), 0.228 * (0.5 + 0.5 * (1.3 * a).cos()), 0.0], force_n: f }
            })
            .collect();
        validate(&t, &contacts, 0.05).unwrap();
        let (mut dense, mut sparse) = (LoadGrid::default(), LoadGrid::default());
        dense.distribute(&t, &contacts);
        sparse.distribute_sparse(&GridPlace::of(&t), &contacts);
        assert!(dense.cells.len() > 20);
        assert_eq!(dense.cells, sparse.cells);
    }

    #[test]
    fn bad_contacts_are_named() {
        let t = crate::plain(TerrainGrid { columns: [4, 4], layers: 2, ..Default::default() }, |_, _| 0.0).unwrap();
        let ok = ContactForce { position_m: [0.05, 0.05, 0.0], force_n: [0.0, 0.0, -1.0] };
        let nan = ContactForce { force_n: [0.0, f64::NAN, 0.0], ..ok };
        let far = ContactForce { position_m: [5.0, 0.05, 0.0], ..ok };
        match validate(&t, &[ok, nan], 0.05) {
            Err(StepError::NonFinite { index: 1, what: "force_n", .. }) => {}
            other => panic!("{other:?}"),
        }
        let msg = validate(&t, &[ok, ok, far], 0.05).unwrap_err().to_string();
        assert!(msg.contains("contact 2") && msg.contains("5.0000"), "{msg}");
        assert_eq!(validate(&t, &[ok], 0.0), Err(StepError::BadTimeStep(0.0)));
    }
}
