//! Rectangles of columns: the loads' reach as disjoint regions, which the CPU step updates.

use crate::loads::LoadedCell;

/// An inclusive rectangle of columns.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Region {
    pub i0: usize,
    pub i1: usize,
    pub j0: usize,
    pub j1: usize,
}

impl Region {
    /// The smallest region holding both.
    pub fn union(self, o: Region) -> Region {
        Region { i0: self.i0.min(o.i0), i1: self.i1.max(o.i1), j0: self.j0.min(o.j0), j1: self.j1.max(o.j1) }
    }
    /// The smallest region holding both, where there are any.
    pub fn union_of(a: Option<Region>, b: Option<Region>) -> Option<Region> {
        match (a, b) {
            (Some(a), Some(b)) => Some(a.union(b)),
            (a, b) => a.or(b),
        }
    }

    /// Whether the two regions share a column.
    pub fn overlaps(&self, o: &Region) -> bool {
        self.i0 <= o.i1 && o.i0 <= self.i1 && self.j0 <= o.j1 && o.j0 <= self.j1
    }

    /// Whether column (i, j) is in the region.
    pub fn contains(&self, i: usize, j: usize) -> bool {
        (self.i0..=self.i1).contains(&i) && (self.j0..=self.j1).contains(&j)
    }

    /// The region of one cell's column.
    pub fn of_cell(c: &LoadedCell) -> Region {
        let (i, j) = (c.i as usize, c.j as usize);
        Region { i0: i, i1: i, j0: j, j1: j }
    }

    /// This region grown by `reach` columns on every side, within a grid of `size` columns.
    pub fn grown(self, reach: usize, size: [usize; 2]) -> Region {
        Region {
            i0: self.i0.saturating_sub(reach),
            i1: (self.i1 + reach).min(size[0] - 1),
            j0: self.j0.saturating_sub(reach),
            j1: (self.j1 + reach).min(size[1] - 1),
        }
    }
}

/// The columns within `reach` of any loaded cell.
pub fn reach_region(cells: &[LoadedCell], reach: usize, size: [usize; 2]) -> Option<Region> {
    cells.iter().map(Region::of_cell).reduce(Region::union).map(|r| r.grown(reach, size))
}

/// The columns within `reach` of the loaded cells as disjoint regions: each cell's reach box,
/// merged with every box it overlaps.
pub fn reach_regions(cells: &[LoadedCell], reach: usize, size: [usize; 2]) -> Vec<Region> {
    let mut out = Vec::new();
    reach_regions_into(cells, reach, size, &mut out);
    out
}

/// [`reach_regions`] into a reused buffer (no allocation once it has grown).
pub fn reach_regions_into(cells: &[LoadedCell], reach: usize, size: [usize; 2], out: &mut Vec<Region>) {
    out.clear();
    for c in cells {
        let b = Region::of_cell(c).grown(reach, size);
        match out.iter_mut().find(|r| r.overlaps(&b)) {
            Some(r) => *r = r.union(b),
            None => out.push(b),
        }
    }
    merge_overlapping(out);
}

/// Replaces overlapping regions by their bounding regions until none overlap; sorted.
pub fn merge_overlapping(regions: &mut Vec<Region>) {
    loop {
        let mut merged = false;
        let mut k = 0;
        while k < regions.len() {
            if let Some(m) = (k + 1..regions.len()).find(|&m| regions[k].overlaps(&regions[m])) {
                let o = regions.swap_remove(m);
                regions[k] = regions[k].union(o);
                merged = true;
            } else {
                k += 1;
            }
        }
        if !merged {
            break;
        }
    }
    regions.sort_unstable_by_key(|r| (r.j0, r.i0));
}
