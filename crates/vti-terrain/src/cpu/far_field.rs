//! The two-rate step (`far_field_every_steps` = N > 1), an approximation: the elements near
//! the loads (within `near_field_m` of a loaded column) every step, the far field — the rest
//! of the loads' reach — every N-th step, by the time since.
//!
//! Why it is close: beyond the near field the stress is far below the elastic bound σ_e (on
//! W4's soil, a few kPa against ~53), so a far element follows its rebound line, whose state
//! depends on the current stress alone, not on the path or the time between updates; its
//! elastic work telescopes (the work of one update from σ₁ to σ₃ is that of two, σ₁ → σ₂ → σ₃).
//! What N costs is the lag: a far element's density (and its column's height) holds the stress
//! of up to N − 1 steps before, and the energy of its rebound is booked on the far-field steps.
//! An element that does yield out there (a load heavy for its near field) advances by N steps'
//! time on the law's lag, at the stress of the far-field step. BENCHMARKS.md measures it.
//!
//! The near field of a step ([`near_fields`]): the loaded cells' near-reach boxes, merged where
//! they overlap, and where a box's loads are within reach of another's columns; so each box
//! holds every load within reach of its columns, and (the near reach at most the reach) each
//! lies inside one of the step's regions.

use super::{clear_power, reach_regions_into, CpuBackend, FarField, Region, RowOut};
use crate::loads::{ContactForce, LoadedCell};

/// What the two-rate step keeps between steps besides [`crate::ActiveRegions`].
#[derive(Debug, Default)]
pub(super) struct TwoRate {
    near: Vec<Region>,
    /// The columns the last far-field step updated (their power is cleared at the next one
    /// where it does not reach them). Not in a checkpoint: a resumed run clears none at its
    /// first far-field step (the soil state is the same).
    far_updated: Vec<Region>,
}

impl CpuBackend {
    /// One step of the two-rate scheme over this step's regions (`self.current`).
    pub(super) fn step_two_rate(&mut self, contacts: &[ContactForce], dt_s: f64, every: u32) -> RowOut {
        let size = self.terrain.size();
        let near_reach = self.terrain.grid().near_columns();
        let mut near = std::mem::take(&mut self.two_rate.near);
        near_fields(&self.loads.cells, near_reach, self.terrain.tables().reach(), size, &mut near);
        let out = if self.terrain.tick.is_multiple_of(every as u64) {
            let mut regions = std::mem::take(&mut self.regions);
            let previous = self.active.far_step(&self.current, &near, &mut regions);
            clear_power(&mut self.terrain, previous, &regions);
            clear_power(&mut self.terrain, &self.two_rate.far_updated, &regions);
            // The far field's time: the steps since its last update (this one alone, the first).
            let since = (self.terrain.tick + 1).min(every as u64);
            let far = FarField { near: &near, dt_s: since as f64 * dt_s };
            let out = self.step_regions(&regions, contacts, dt_s, Some(far));
            self.two_rate.far_updated.clone_from(&regions);
            self.regions = regions;
            out
        } else {
            let previous = self.active.near_step(&near);
            clear_power(&mut self.terrain, previous, &near);
            self.step_regions(&near, contacts, dt_s, None)
        };
        self.two_rate.near = near;
        out
    }
}

/// The near fields of `cells`: their boxes within `near_reach` ([`reach_regions_into`]), then
/// any two merged (into their bounding box) while one's loads lie within `reach` of the
/// other's columns. Disjoint, sorted; every load within reach of a box's columns is in it.
pub fn near_fields(cells: &[LoadedCell], near_reach: usize, reach: usize, size: [usize; 2], out: &mut Vec<Region>) {
    reach_regions_into(cells, near_reach, size, out);
    // The bounding box of a box's loads.
    let loads_in =
        |b: &Region| cells.iter().filter(|c| b.contains(c.i as usize, c.j as usize)).map(Region::of_cell).reduce(Region::union);
    'merge: loop {
        for a in 0..out.len() {
            let grown = out[a].grown(reach, size);
            for b in 0..out.len() {
                if a != b && loads_in(&out[b]).is_some_and(|l| l.overlaps(&grown)) {
                    let (keep, gone) = (a.min(b), a.max(b));
                    out[keep] = out[keep].union(out[gone]);
                    out.remove(gone);
                    super::merge_overlapping(out);
                    continue 'merge;
                }
            }
        }
        break;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cells(at: &[(u32, u32)]) -> Vec<LoadedCell> {
        at.iter().map(|&(i, j)| LoadedCell { i, j, normal_pa: 1.0, shear_x_pa: 0.0, shear_y_pa: 0.0 }).collect()
    }

    /// Two wheels' near boxes stay apart where neither's loads reach the other's columns, and
    /// are merged where they do (then the box holds both); every box holds its loads.
    #[test]
    fn near_fields_merge_only_where_loads_reach_the_other_box() {
        let size = [200, 100];
        let (near, reach) = (3, 10);
        let mut out = Vec::new();
        // 30 columns apart: boxes 7 wide, loads 30 − 3 = 27 > 10 from the other box.
        near_fields(&cells(&[(20, 50), (21, 50), (50, 50)]), near, reach, size, &mut out);
        assert_eq!(out, vec![Region { i0: 17, i1: 24, j0: 47, j1: 53 }, Region { i0: 47, i1: 53, j0: 47, j1: 53 }]);
        // 12 apart: the boxes do not overlap (6 + 1 columns between them) but the loads at 31
        // are 9 ≤ 10 columns from the first box's edge at 22: one box.
        near_fields(&cells(&[(19, 50), (31, 50)]), near, reach, size, &mut out);
        assert_eq!(out, vec![Region { i0: 16, i1: 34, j0: 47, j1: 53 }]);
        // At the grid's edge the boxes are clipped.
        near_fields(&cells(&[(1, 0)]), near, reach, size, &mut out);
        assert_eq!(out, vec![Region { i0: 0, i1: 4, j0: 0, j1: 3 }]);
    }
}
