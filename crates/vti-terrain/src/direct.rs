//! The direct stress sum: the wheel-induced stress of an element from every loaded cell in
//! reach, read from the exact influence tables (mirrored by sign flips; the y kernel and the
//! heading harmonics' sine partners as transposes; docs/PHYSICS.md §2.4–§2.5), f64
//! accumulation of the f32 tables in the cells' order.

use crate::loads::LoadedCell;
use crate::tables::{signs, InfluenceTables, ENTRY};

/// Wheel-induced stress at every layer of column (i, j) from the loaded cells, summed in the
/// cells' order (f64 accumulation of the f32 tables).
#[inline]
pub fn column_stress(tables: &InfluenceTables, cells: &[LoadedCell], i: usize, j: usize, out: &mut [[f64; 6]]) {
    layer_stress(tables, cells, i, j, 0, &ALL, out)
}

/// All six stress components (xx, yy, zz, xy, xz, yz).
pub(crate) const ALL: [usize; 6] = [0, 1, 2, 3, 4, 5];

/// [`column_stress`] for the layers `k0..k0 + out.len()` of column (i, j), components `comps`
/// only (the others 0). Each component is summed alone, so it has the same bits whichever
/// others are asked for.
#[inline]
pub fn layer_stress(
    tables: &InfluenceTables,
    cells: &[LoadedCell],
    i: usize,
    j: usize,
    k0: usize,
    comps: &[usize],
    out: &mut [[f64; 6]],
) {
    // The component sets the step asks for, each as a constant (its loops unrolled: the whole
    // tensor of the full-law elements was a tenth of a W4 step's instructions), the same
    // operations on each component as any other set.
    if comps == ALL {
        layer_stress_of(tables, cells, i, j, k0, &ALL, out)
    } else if comps == [2] {
        layer_stress_of(tables, cells, i, j, k0, &[2], out)
    } else {
        layer_stress_of(tables, cells, i, j, k0, comps, out)
    }
}

/// [`layer_stress`] (inlined into each call, so a constant `comps` unrolls).
#[inline(always)]
fn layer_stress_of(
    tables: &InfluenceTables,
    cells: &[LoadedCell],
    i: usize,
    j: usize,
    k0: usize,
    comps: &[usize],
    out: &mut [[f64; 6]],
) {
    let reach = tables.reach() as i64;
    let (harmonics, hs) = (tables.harmonics(), tables.harmonic_stride());
    for s in out.iter_mut() {
        *s = [0.0; 6];
    }
    // The y kernel is the x kernel with the axes exchanged: T_y(di, dj) = Tᵀ_x(dj, di); so are
    // the harmonics' sine partners.
    const SWAP: [usize; 6] = [1, 0, 2, 3, 5, 4];
    let mut weights = [0.0f64; 2 * (crate::tables::MAX_HARMONICS - 1)];
    for cell in cells {
        let (di, dj) = (i as i64 - cell.i as i64, j as i64 - cell.j as i64);
        if di.abs() > reach || dj.abs() > reach {
            continue;
        }
        let sg = signs(di, dj);
        let block = tables.block(di.unsigned_abs() as usize, dj.unsigned_abs() as usize);
        let (tn, tx, ty) = (cell.normal_pa as f64, cell.shear_x_pa as f64, cell.shear_y_pa as f64);
        for (k, acc) in (k0..).zip(out.iter_mut()) {
            let e = &block[k * ENTRY..(k + 1) * ENTRY];
            for &c in comps {
                acc[c] += tn * (sg[c] * e[c]) as f64 + tx * (sg[6 + c] * e[6 + c]) as f64;
            }
        }
        if ty == 0.0 {
            continue;
        }
        let sgt = signs(dj, di);
        let blockt = tables.block(dj.unsigned_abs() as usize, di.unsigned_abs() as usize);
        for (k, acc) in (k0..).zip(out.iter_mut()) {
            let e = &blockt[k * ENTRY + 6..(k + 1) * ENTRY];
            for &c in comps {
                let src = SWAP[c];
                acc[c] += ty * (sgt[6 + src] * e[src]) as f64;
            }
        }
        if harmonics == 1 || tx == 0.0 {
            continue;
        }
        // A traction off the axes: the harmonics k = 3 … 2H − 1 (docs/PHYSICS.md §2.5).
        let w = &mut weights[..2 * (harmonics - 1)];
        vti_soil::stress::heading_weights(tx, ty, w);
        let (hb, hbt) = (
            tables.harmonic_block(di.unsigned_abs() as usize, dj.unsigned_abs() as usize),
            tables.harmonic_block(dj.unsigned_abs() as usize, di.unsigned_abs() as usize),
        );
        for (k, acc) in (k0..).zip(out.iter_mut()) {
            for (h, w) in w.chunks_exact(2).enumerate() {
                let at = k * hs + 6 * h;
                let (e, et) = (&hb[at..at + 6], &hbt[at..at + 6]);
                for &c in comps {
                    let src = SWAP[c];
                    acc[c] += w[0] * (sg[6 + c] * e[c]) as f64 + w[1] * (sgt[6 + src] * et[src]) as f64;
                }
            }
        }
    }
}
