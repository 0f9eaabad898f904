//! `$ROAD_CRG_MODS`: the OpenCRG modifiers of a file, applied as the C library applies them
//! (`crgDataSetModifiersApply`, checked against pycrg with `apply_modifiers=True` in
//! `tests/crg_handwritten.rs`): first the scaling of the elevation grid, slope, banking,
//! length, width and curvature, then the grid's NaN handling, then the reference line is built,
//! then the road is moved — by a reference point (`refpoint_*`: the point at (u, v) goes to
//! (x, y, z) with heading φ) or by an offset of the reference line (`refline_*`).
//!
//! A file without the block is read in its own frame: VTI applies none of OpenCRG's default
//! modifiers (which move the road's start to the origin at heading 0 and fill NaNs from the
//! nearest value). Keys the C library does not know are ignored, as it ignores them.

use super::{fail, CrgRoad, Entry, RawRoad};
use crate::heightmap::HeightmapError;
use std::path::Path;

/// What the grid's NaNs become (`grid_nan_mode`).
#[derive(Debug, Clone, Copy, PartialEq)]
enum NanMode {
    /// 0: they stay NaN (no data there).
    Keep,
    /// 1: they become `grid_nan_offset`.
    Set(f64),
    /// 2: each takes the nearest valid value of its cross section (from the right, then, for
    /// the left edge's, from the left).
    KeepLast,
}

/// Where the road is moved to.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Placement {
    None,
    /// The road point at (`ref_u`, `ref_v`) goes to (x, y, z) with heading φ; `line` is the
    /// line of the first `refpoint_` key.
    RefPoint {
        to: [f64; 4],
        line: usize,
    },
    /// The reference line turned by φ about `center` (default its start), then shifted by
    /// (x, y, z).
    RefLine {
        offset: [f64; 4],
        center: [Option<f64>; 2],
    },
}

/// A parsed `$ROAD_CRG_MODS` block.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Modifiers {
    scale_z: Option<f64>,
    scale_slope: Option<f64>,
    scale_banking: Option<f64>,
    scale_length: Option<f64>,
    scale_width: Option<f64>,
    scale_curvature: Option<f64>,
    nan: Option<NanMode>,
    /// The reference point's u and v: absolute, or a fraction of the road's range plus an
    /// offset (resolved once the road is built).
    ref_u: Option<RefCoord>,
    ref_v: Option<RefCoord>,
    place: Placement,
}

/// A reference point coordinate: `refpoint_u` or `refpoint_u_fraction` (+ `refpoint_u_offset`).
#[derive(Debug, Clone, Copy, PartialEq)]
enum RefCoord {
    At(f64),
    Fraction(f64, f64),
}

impl RefCoord {
    fn resolve(self, first: f64, last: f64) -> f64 {
        match self {
            RefCoord::At(x) => x,
            RefCoord::Fraction(f, offset) => first + f * (last - first) + offset,
        }
    }
}

impl Modifiers {
    /// The block's entries (lower-case keys; the last of a key given twice wins).
    pub(crate) fn parse(path: &Path, entries: &[Entry]) -> Result<Modifiers, HeightmapError> {
        let get = |k: &str| entries.iter().rev().find(|(key, _, _)| key == k).map(|(_, v, l)| (*v, *l));
        let val = |k: &str| get(k).map(|(v, _)| v);
        let positive = |k: &str| -> Result<Option<f64>, HeightmapError> {
            match get(k) {
                Some((v, l)) if v <= 0.0 => Err(fail(path, Some(l), format!("$ROAD_CRG_MODS: {k} = {v} must be > 0"))),
                other => Ok(other.map(|(v, _)| v)),
            }
        };
        let nan = match get("grid_nan_mode") {
            None => None,
            // The C library reads the mode with atoi.
            Some((m, l)) => Some(match m.trunc() as i64 {
                0 => NanMode::Keep,
                1 => NanMode::Set(val("grid_nan_offset").unwrap_or(0.0)),
                2 => {
                    if let Some((o, lo)) = get("grid_nan_offset").filter(|(o, _)| *o != 0.0) {
                        return Err(fail(
                            path,
                            Some(lo),
                            format!(
                                "$ROAD_CRG_MODS: grid_nan_offset = {o} with grid_nan_mode = 2 is not applied: the C library \
                                 adds it to single cells only; fill the NaNs in the file or use grid_nan_mode = 1"
                            ),
                        ));
                    }
                    NanMode::KeepLast
                }
                _ => {
                    return Err(fail(
                        path,
                        Some(l),
                        format!(
                        "$ROAD_CRG_MODS: grid_nan_mode = {m}: known are 0 (keep NaN), 1 (set to grid_nan_offset), 2 (keep last)"
                    ),
                    ))
                }
            }),
        };
        let coord = |at: &str, frac: &str, off: &str| match (val(at), val(frac)) {
            (_, Some(f)) => Some(RefCoord::Fraction(f, val(off).unwrap_or(0.0))),
            (Some(x), None) => Some(RefCoord::At(x)),
            (None, None) => None,
        };
        let (ref_u, ref_v) = (
            coord("refpoint_u", "refpoint_u_fraction", "refpoint_u_offset"),
            coord("refpoint_v", "refpoint_v_fraction", "refpoint_v_offset"),
        );
        let point_keys = [
            "refpoint_x",
            "refpoint_y",
            "refpoint_z",
            "refpoint_phi",
            "refpoint_u",
            "refpoint_u_fraction",
            "refpoint_v",
            "refpoint_v_fraction",
        ];
        let line_keys = ["refline_offset_x", "refline_offset_y", "refline_offset_z", "refline_offset_phi"];
        let place = if let Some(line) = point_keys.iter().filter_map(|k| get(k)).map(|(_, l)| l).min() {
            // Unset target coordinates are 0, as in the C library.
            let to = ["refpoint_x", "refpoint_y", "refpoint_z", "refpoint_phi"].map(|k| val(k).unwrap_or(0.0));
            Placement::RefPoint { to, line }
        } else if line_keys.iter().any(|k| get(k).is_some()) {
            Placement::RefLine {
                offset: line_keys.map(|k| val(k).unwrap_or(0.0)),
                center: [val("refline_rotcenter_x"), val("refline_rotcenter_y")],
            }
        } else {
            Placement::None
        };
        Ok(Modifiers {
            scale_z: val("scale_z_grid"),
            scale_slope: val("scale_slope"),
            scale_banking: val("scale_banking"),
            scale_length: positive("scale_length")?,
            scale_width: positive("scale_width")?,
            scale_curvature: val("scale_curvature"),
            nan,
            ref_u,
            ref_v,
            place,
        })
    }

    /// The scaling and the NaN handling, on the road as the file gives it.
    pub(crate) fn scale_and_fill(&self, _path: &Path, raw: &mut RawRoad) -> Result<(), HeightmapError> {
        if let Some(f) = self.scale_z {
            raw.z.iter_mut().for_each(|z| *z *= f);
        }
        if let Some(f) = self.scale_slope {
            if let Some(s) = &mut raw.slope {
                s.iter_mut().for_each(|x| *x *= f);
            }
            raw.start_slope = raw.start_slope.map(|s| s * f);
            // The header's end z no longer holds (as the C library drops it).
            raw.end_z = None;
        }
        if let Some(f) = self.scale_banking {
            if let Some(b) = &mut raw.bank {
                b.iter_mut().for_each(|x| *x *= f);
            }
            raw.start_bank *= f;
        }
        if let Some(f) = self.scale_length {
            raw.du *= f;
            // The header's end x/y and z no longer hold (as the C library drops them).
            raw.end_xy = None;
            raw.end_z = None;
        }
        if let Some(f) = self.scale_width {
            raw.v.iter_mut().for_each(|v| *v *= f);
            raw.bank_v_max *= f;
        }
        if let (Some(f), Some(phi)) = (self.scale_curvature, &mut raw.phi) {
            raw.end_xy = None;
            let p0 = raw.start_phi;
            phi.iter_mut().skip(1).for_each(|p| *p = p0 + f * (*p - p0));
        }
        let nv = raw.v.len();
        match self.nan {
            None | Some(NanMode::Keep) => {}
            Some(NanMode::Set(x)) => raw.z.iter_mut().filter(|z| z.is_nan()).for_each(|z| *z = x),
            Some(NanMode::KeepLast) => {
                for row in raw.z.chunks_mut(nv) {
                    for j in 1..nv {
                        if row[j].is_nan() {
                            row[j] = row[j - 1];
                        }
                    }
                    for j in (1..nv).rev() {
                        if row[j - 1].is_nan() && !row[j].is_nan() {
                            row[j - 1] = row[j];
                        }
                    }
                }
            }
        }
        Ok(())
    }

    /// The move to a new place, on the built road (`start_phi`: the reference line's heading
    /// at its start, which the C library takes for a reference point before 0.5 m of road).
    pub(crate) fn place(&self, path: &Path, road: &mut CrgRoad, start_phi: f64) -> Result<(), HeightmapError> {
        let (u_first, u_last) = (road.u0_m, road.u0_m + (road.nu() - 1) as f64 * road.du_m);
        let (v_first, v_last) = (road.v_m[0], road.v_m[road.v_m.len() - 1]);
        match self.place {
            Placement::None => {}
            Placement::RefPoint { to, line } => {
                let u = self.ref_u.map_or(u_first, |c| c.resolve(u_first, u_last));
                let v = self.ref_v.map_or(0.0, |c| c.resolve(v_first, v_last));
                let off = || {
                    fail(path, Some(line), format!("$ROAD_CRG_MODS: the reference point (u {u} m, v {v} m) is not on the road"))
                };
                let from = road.uv_to_xy(u, v).ok_or_else(off)?;
                let z = road.uv_to_z(u, v).ok_or_else(off)?;
                let heading = road.heading_at(u, start_phi);
                road.rigid_move(from, to[3] - heading, [to[0] - from[0], to[1] - from[1]], to[2] - z);
            }
            Placement::RefLine { offset, center } => {
                let s = road.start_xy_m;
                road.rigid_move(
                    [center[0].unwrap_or(s[0]), center[1].unwrap_or(s[1])],
                    offset[3],
                    [offset[0], offset[1]],
                    offset[2],
                );
            }
        }
        Ok(())
    }
}

impl CrgRoad {
    /// The reference line's heading at u, as the C library's `crgDataEvaluv2pk` gives it
    /// (checked with pycrg's `uv_to_pk`): the heading of the segment u lies on, the start
    /// heading within 0.5 m (at least one section) of the start.
    pub(crate) fn heading_at(&self, u: f64, start_phi: f64) -> f64 {
        let nu = self.nu();
        let g = (u - self.u0_m) / self.du_m;
        let i = if g < 0.0 { 0 } else { (g as usize).min(nu - 2) };
        let n = ((0.5 / self.du_m) as usize).max(1);
        if n > i {
            start_phi
        } else {
            self.phi_rad[i]
        }
    }

    /// Turns the road by `angle` about `center`, then shifts it by `shift` and raises it by
    /// `dz`.
    pub(crate) fn rigid_move(&mut self, center: [f64; 2], angle: f64, shift: [f64; 2], dz: f64) {
        let (s, c) = angle.sin_cos();
        let turn = |p: &mut [f64; 2]| {
            let [dx, dy] = [p[0] - center[0], p[1] - center[1]];
            *p = [center[0] + c * dx - s * dy + shift[0], center[1] + s * dx + c * dy + shift[1]];
        };
        turn(&mut self.start_xy_m);
        if let Some(end) = &mut self.end_xy_m {
            turn(end);
        }
        self.phi_rad.iter_mut().for_each(|p| *p += angle);
        self.ref_z_m.iter_mut().for_each(|z| *z += dz);
    }
}
