//! ASAM OpenCRG road surfaces (`.crg`): the text header (`$ROAD_CRG`, `$KD_DEFINITION`, …),
//! the four data formats (LRFI and LDFI text, KRBI and KDBI big-endian binary), and the
//! reference line with its heading, slope and banking.
//!
//! Geometry, as the OpenCRG C library evaluates it (checked against `pycrg`, which wraps it,
//! in `tests/crg_pycrg.rs`): the reference line is a polyline of `nu` cross sections `du`
//! apart; `phi[i]` (i ≥ 1) is the heading of the segment from section i − 1 to i. A cross
//! section lies along the mitre of its two segments' normals, scaled by 1/cos(Δφ/2), so
//! adjacent quads share edges; inside a quad, position and elevation are bilinear in (u, v).
//! The elevation is the grid value plus the reference line's z (integrated from the slope)
//! plus banking·v. The file's own coordinates are used: OpenCRG's default modifiers (which
//! move the road's start to the origin at heading 0) are not applied, and files that carry a
//! `$ROAD_CRG_MODS` block are refused rather than half-understood. The header is read as the
//! C library reads it (checked on hand-written files in `tests/crg_handwritten.rs`): `!` starts
//! a comment anywhere, `U:` lines are ignored, a field with a leading `*` is NaN, text may be
//! ISO-8859-1, absent keys take the library's defaults.

use crate::heightmap::{Budget, Heightmap, HeightmapError, MAX_CELLS};
use std::path::Path;

/// A road surface read from a CRG file.
#[derive(Debug, Clone, PartialEq)]
pub struct CrgRoad {
    /// u of the first cross section, m.
    pub u0_m: f64,
    /// Distance between cross sections, m.
    pub du_m: f64,
    /// Lateral positions of the long sections (positive left), strictly increasing, m.
    pub v_m: Vec<f64>,
    /// Elevations relative to the reference line, `nu × nv` (cross section major), m; NaN
    /// outside a road of varying width.
    pub z_m: Vec<f64>,
    /// Reference line start (x, y), m.
    pub start_xy_m: [f64; 2],
    /// Heading of each segment (`nu − 1` values), rad.
    pub phi_rad: Vec<f64>,
    /// Reference line elevation at each cross section, m.
    pub ref_z_m: Vec<f64>,
    /// Banking (cross slope) at each cross section, m/m.
    pub bank: Vec<f64>,
}

/// The data formats of the `#:` line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CrgFormat {
    /// Text, 10 characters a value, 8 values a line.
    Lrfi,
    /// Text, 20 characters a value, 4 values a line.
    Ldfi,
    /// Binary big-endian float32.
    Krbi,
    /// Binary big-endian float64.
    Kdbi,
}

impl CrgFormat {
    fn parse(s: &str) -> Option<CrgFormat> {
        match s.trim().to_ascii_uppercase().as_str() {
            "LRFI" => Some(CrgFormat::Lrfi),
            "LDFI" => Some(CrgFormat::Ldfi),
            "KRBI" => Some(CrgFormat::Krbi),
            "KDBI" => Some(CrgFormat::Kdbi),
            _ => None,
        }
    }
    fn name(self) -> &'static str {
        match self {
            CrgFormat::Lrfi => "LRFI",
            CrgFormat::Ldfi => "LDFI",
            CrgFormat::Krbi => "KRBI",
            CrgFormat::Kdbi => "KDBI",
        }
    }
    /// (characters a value, values a line) of the text formats.
    fn text_layout(self) -> Option<(usize, usize)> {
        match self {
            CrgFormat::Lrfi => Some((10, 8)),
            CrgFormat::Ldfi => Some((20, 4)),
            _ => None,
        }
    }
}

fn fail(path: &Path, line: Option<usize>, problem: impl Into<String>) -> HeightmapError {
    HeightmapError { path: path.to_path_buf(), line, problem: problem.into() }
}

/// What a data channel holds.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Channel {
    Phi,
    Slope,
    Banking,
    /// A long section; `Some(v)` when the definition gives its position.
    Section(Option<f64>),
}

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
const RING_CELLS: f64 = 1.5;

/// The C library's default `reference_line_increment` and `long_section_v_increment`, m.
const DEFAULT_INCREMENT_M: f64 = 0.01;

/// A header line as text: UTF-8, else ISO-8859-1 (every byte a character, as the C library
/// reads it); without its line end. `None` for a line with control bytes other than tab.
fn header_text(raw: &[u8]) -> Option<std::borrow::Cow<'_, str>> {
    let raw = raw.strip_suffix(b"\r").unwrap_or(raw);
    if raw.iter().any(|&b| b < 0x20 && b != b'\t') {
        return None;
    }
    Some(match std::str::from_utf8(raw) {
        Ok(s) => std::borrow::Cow::Borrowed(s),
        Err(_) => std::borrow::Cow::Owned(raw.iter().map(|&b| b as char).collect()),
    })
}

/// Most cross sections × long sections a CRG file may have (a guard against hostile headers).
pub const MAX_CRG_VALUES: usize = 100_000_000;

/// Reads a CRG file.
pub fn read_crg(path: &Path) -> Result<CrgRoad, HeightmapError> {
    let bytes = std::fs::read(path).map_err(|e| fail(path, None, format!("cannot read: {e}")))?;
    parse_crg(path, &bytes)
}

/// Parses CRG bytes (see [`read_crg`]); `path` names them in errors.
pub fn parse_crg(path: &Path, bytes: &[u8]) -> Result<CrgRoad, HeightmapError> {
    // The header is text up to and including the line of `$$$$…`.
    let mut pos = 0;
    let mut line_no = 0;
    let mut block = String::new();
    let mut road: Vec<(String, f64, usize)> = Vec::new();
    let mut format = None;
    let mut channels: Vec<(Channel, usize)> = Vec::new();
    let mut header_end = None;
    while pos < bytes.len() {
        let end = bytes[pos..].iter().position(|&b| b == b'\n').map_or(bytes.len(), |k| pos + k);
        line_no += 1;
        let raw = &bytes[pos..end];
        pos = (end + 1).min(bytes.len());
        let line = header_text(raw).ok_or_else(|| fail(path, Some(line_no), "the header is not text"))?;
        // A `!` starts a comment anywhere on a header line, as in the C library.
        let t = line.split('!').next().unwrap_or("").trim();
        if t.starts_with("$$$$") {
            header_end = Some(pos);
            break;
        }
        if t.is_empty() || t.starts_with('*') {
            continue;
        }
        if let Some(name) = t.strip_prefix('$') {
            let name = name.trim().to_ascii_uppercase();
            if name.is_empty() {
                block.clear();
            } else {
                if name == "ROAD_CRG_MODS" {
                    return Err(fail(path, Some(line_no), "$ROAD_CRG_MODS: modifiers are not supported; apply them to the data"));
                }
                if name == "ROAD_CRG_FILE" {
                    return Err(fail(path, Some(line_no), "$ROAD_CRG_FILE: file references are not supported"));
                }
                block = name;
            }
            continue;
        }
        match block.as_str() {
            "ROAD_CRG" => {
                let (k, v) = t.split_once('=').ok_or_else(|| fail(path, Some(line_no), format!("`{t}` is not `key = value`")))?;
                let v = v.trim();
                let value: f64 =
                    v.parse().map_err(|_| fail(path, Some(line_no), format!("`{}`: `{v}` is not a number", k.trim())))?;
                if !value.is_finite() {
                    return Err(fail(path, Some(line_no), format!("`{}` = {value} is not finite", k.trim())));
                }
                road.push((k.trim().to_ascii_lowercase(), value, line_no));
            }
            "KD_DEFINITION" => {
                if let Some(f) = t.strip_prefix("#:") {
                    format = Some(CrgFormat::parse(f).ok_or_else(|| {
                        fail(path, Some(line_no), format!("data format `{}`: known are LRFI, LDFI, KRBI, KDBI", f.trim()))
                    })?);
                } else if t.starts_with("U:") {
                    // The independent channel (reference line u): the C library ignores it;
                    // u comes from $ROAD_CRG's start and increment.
                } else if let Some(d) = t.strip_prefix("D:") {
                    let name = d.split(',').next().unwrap_or("").trim().to_ascii_lowercase();
                    let ch =
                        if name == "reference line phi" {
                            Channel::Phi
                        } else if name == "reference line slope" {
                            Channel::Slope
                        } else if name == "reference line banking" {
                            Channel::Banking
                        } else if let Some(rest) = name.strip_prefix("long section at v =") {
                            let v: f64 =
                                rest.trim().parse().ok().filter(|v: &f64| v.is_finite()).ok_or_else(|| {
                                    fail(path, Some(line_no), format!("`{name}`: the v position is not a number"))
                                })?;
                            Channel::Section(Some(v))
                        } else if name.starts_with("long section") {
                            Channel::Section(None)
                        } else {
                            return Err(fail(path, Some(line_no), format!("unknown data channel `{name}`")));
                        };
                    channels.push((ch, line_no));
                } else {
                    return Err(fail(path, Some(line_no), format!("`{t}` is not a channel definition")));
                }
            }
            _ => {} // $CT comments, $ROAD_CRG_OPTS (evaluation options) and unknown blocks
        }
    }
    let data_start = header_end.ok_or_else(|| fail(path, None, "no `$$$$…` line ends the header (truncated file?)"))?;
    let format = format.ok_or_else(|| fail(path, None, "$KD_DEFINITION has no `#:` format line"))?;
    let get = |k: &str| road.iter().find(|(key, _, _)| key == k).map(|(_, v, _)| *v);
    let sections: Vec<Option<f64>> = channels
        .iter()
        .filter_map(|(c, _)| match c {
            Channel::Section(v) => Some(*v),
            _ => None,
        })
        .collect();
    let nv = sections.len();
    if nv < 2 {
        return Err(fail(path, None, format!("{nv} long sections: need at least 2")));
    }
    for ch in [Channel::Phi, Channel::Slope, Channel::Banking] {
        if let Some((_, l)) = channels.iter().filter(|(c, _)| *c == ch).nth(1) {
            return Err(fail(path, Some(*l), format!("channel {ch:?} is defined twice")));
        }
    }
    // The C library's defaults for absent keys.
    let u0 = get("reference_line_start_u").unwrap_or(0.0);
    let du = get("reference_line_increment").unwrap_or(DEFAULT_INCREMENT_M);
    if du.is_nan() || du <= 0.0 {
        return Err(fail(path, None, format!("reference_line_increment = {du} must be > 0")));
    }
    // Lateral positions.
    let v: Vec<f64> = if sections.iter().all(Option::is_some) {
        sections.iter().map(|v| v.unwrap_or(0.0)).collect()
    } else {
        // As the C library: from the right edge by the increment (`long_section_v_left` is not
        // used to derive it), each with its default.
        let right = get("long_section_v_right").unwrap_or(0.0);
        let inc = get("long_section_v_increment").unwrap_or(DEFAULT_INCREMENT_M);
        (0..nv).map(|j| right + j as f64 * inc).collect()
    };
    if !v.windows(2).all(|w| w[1] > w[0]) {
        return Err(fail(path, None, "the long sections' v positions must increase strictly"));
    }
    // Records.
    let nch = channels.len();
    let data = &bytes[data_start..];
    let declared_nu = match get("reference_line_end_u") {
        Some(end) => {
            let n = (end - u0) / du;
            if !(n.is_finite() && n >= 0.0 && (n - n.round()).abs() < 1e-3 && n < MAX_CRG_VALUES as f64) {
                return Err(fail(path, None, format!("reference_line_end_u {end} is not start + k·increment")));
            }
            Some(n.round() as usize + 1)
        }
        None => None,
    };
    let values: Vec<f64> = match format.text_layout() {
        Some((width, per_line)) => read_text(path, data, line_no, width, per_line, nch)?,
        None => {
            let size = if format == CrgFormat::Krbi { 4 } else { 8 };
            let nu = declared_nu.ok_or_else(|| fail(path, None, "binary data needs `reference_line_end_u` in $ROAD_CRG"))?;
            let need = nu.checked_mul(nch).filter(|n| *n <= MAX_CRG_VALUES).ok_or_else(|| fail(path, None, "too many values"))?;
            if data.len() < need * size {
                return Err(fail(
                    path,
                    None,
                    format!(
                        "byte {}: the data holds {} values, the header declares {nu} records of {nch} (truncated file?)",
                        data_start + data.len(),
                        data.len() / size
                    ),
                ));
            }
            data[..need * size]
                .chunks_exact(size)
                .map(|c| {
                    if size == 4 {
                        f32::from_be_bytes([c[0], c[1], c[2], c[3]]) as f64
                    } else {
                        f64::from_be_bytes(c.try_into().unwrap_or([0; 8]))
                    }
                })
                .collect()
        }
    };
    let nu = values.len() / nch;
    if let Some(d) = declared_nu {
        if d != nu {
            return Err(fail(path, None, format!("{nu} records of data, the header declares {d}")));
        }
    }
    if nu < 2 {
        return Err(fail(path, None, format!("{nu} cross sections: need at least 2")));
    }
    let mut z = Vec::with_capacity(nu * nv);
    let (mut phi, mut slope, mut bank) = (None::<Vec<f64>>, None::<Vec<f64>>, None::<Vec<f64>>);
    for (c, (ch, _)) in channels.iter().enumerate() {
        let col = || (0..nu).map(|i| values[i * nch + c]).collect::<Vec<f64>>();
        match ch {
            Channel::Phi => phi = Some(col()),
            Channel::Slope => slope = Some(col()),
            Channel::Banking => bank = Some(col()),
            Channel::Section(_) => {}
        }
    }
    let section_cols: Vec<usize> =
        channels.iter().enumerate().filter(|(_, (c, _))| matches!(c, Channel::Section(_))).map(|(k, _)| k).collect();
    for i in 0..nu {
        let row: Vec<f64> = section_cols.iter().map(|&c| values[i * nch + c]).collect();
        if row.iter().all(|x| x.is_nan()) {
            return Err(fail(path, None, format!("cross section {i} (u = {}) has no elevation", u0 + i as f64 * du)));
        }
        z.extend(row);
    }
    let finite_after_first = |name: &str, ch: &Option<Vec<f64>>| -> Result<(), HeightmapError> {
        if let Some(c) = ch {
            if let Some(i) = c.iter().skip(1).position(|x| !x.is_finite()) {
                return Err(fail(path, None, format!("{name} of record {} is not a number", i + 1)));
            }
        }
        Ok(())
    };
    finite_after_first("reference line phi", &phi)?;
    finite_after_first("reference line slope", &slope)?;
    let start_phi = get("reference_line_start_phi").unwrap_or(0.0);
    let phi_rad: Vec<f64> = match &phi {
        Some(p) => p[1..].to_vec(),
        None => vec![start_phi; nu - 1],
    };
    let z0 = get("reference_line_start_z").unwrap_or(0.0);
    // Without a slope channel the C library keeps the start z (the end z is not a ramp target)
    // and follows a start slope where one is given.
    let ref_z_m: Vec<f64> = match (&slope, get("reference_line_start_s")) {
        (Some(s), _) => {
            let mut acc = z0;
            let mut out = vec![z0];
            for &si in &s[1..] {
                acc += du * si;
                out.push(acc);
            }
            out
        }
        (None, Some(s0)) => (0..nu).map(|i| z0 + s0 * i as f64 * du).collect(),
        (None, None) => vec![z0; nu],
    };
    let bank: Vec<f64> = match bank {
        Some(b) => {
            if let Some(i) = b.iter().position(|x| !x.is_finite()) {
                return Err(fail(path, None, format!("reference line banking of record {i} is not a number")));
            }
            b
        }
        None => {
            let b0 = get("reference_line_start_b").unwrap_or(0.0);
            let b1 = get("reference_line_end_b").unwrap_or(b0);
            (0..nu).map(|i| b0 + (b1 - b0) * i as f64 / (nu - 1) as f64).collect()
        }
    };
    let start_xy_m = [get("reference_line_start_x").unwrap_or(0.0), get("reference_line_start_y").unwrap_or(0.0)];
    Ok(CrgRoad { u0_m: u0, du_m: du, v_m: v, z_m: z, start_xy_m, phi_rad, ref_z_m, bank })
}

/// The values of a text data section: fixed-width fields, a record starting on a new line.
fn read_text(
    path: &Path,
    data: &[u8],
    header_lines: usize,
    width: usize,
    per_line: usize,
    nch: usize,
) -> Result<Vec<f64>, HeightmapError> {
    let text = std::str::from_utf8(data).map_err(|_| fail(path, None, "the text data is not text"))?;
    let lines_per_record = nch.div_ceil(per_line);
    let mut values = Vec::new();
    let mut in_record = 0;
    for (k, line) in text.lines().enumerate() {
        let n = header_lines + 1 + k;
        let line = line.trim_end_matches('\r');
        if line.trim().is_empty() {
            continue;
        }
        if !line.is_ascii() {
            return Err(fail(path, Some(n), "data lines must be ASCII"));
        }
        let expect = if in_record + 1 == lines_per_record { nch - in_record * per_line } else { per_line };
        let fields = line.len().div_ceil(width);
        if fields < expect || line.trim_end().len() > expect * width {
            return Err(fail(path, Some(n), format!("{fields} values of {width} characters, this line needs {expect}")));
        }
        for f in 0..expect {
            let s = &line[f * width..((f + 1) * width).min(line.len())];
            let s = s.trim();
            // A field with a leading `*` is NaN (`**********`, `*missing*`, `*`).
            let v = if s.starts_with('*') {
                f64::NAN
            } else {
                s.parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| fail(path, Some(n), format!("value {} `{s}` is not a number", f + 1)))?
            };
            values.push(v);
        }
        if values.len() > MAX_CRG_VALUES {
            return Err(fail(path, Some(n), "too many values"));
        }
        in_record = (in_record + 1) % lines_per_record;
    }
    if in_record != 0 {
        return Err(fail(path, None, "the last record is incomplete (truncated file?)"));
    }
    Ok(values)
}

impl CrgRoad {
    /// Number of cross sections.
    pub fn nu(&self) -> usize {
        self.ref_z_m.len()
    }

    /// Reference line position at each cross section.
    pub fn reference_xy(&self) -> Vec<[f64; 2]> {
        let mut p = vec![self.start_xy_m];
        for &a in &self.phi_rad {
            let [x, y] = *p.last().unwrap_or(&self.start_xy_m);
            p.push([x + self.du_m * a.cos(), y + self.du_m * a.sin()]);
        }
        p
    }

    /// The lateral direction of each cross section: the mitre of its segments' left normals
    /// (length 1/cos(Δφ/2)).
    pub fn section_directions(&self) -> Vec<[f64; 2]> {
        let n = |a: f64| [-a.sin(), a.cos()];
        let nu = self.nu();
        (0..nu)
            .map(|i| {
                let a = n(self.phi_rad[i.saturating_sub(1).min(nu - 2)]);
                let b = n(self.phi_rad[i.min(nu - 2)]);
                let d = 1.0 + a[0] * b[0] + a[1] * b[1];
                [(a[0] + b[0]) / d, (a[1] + b[1]) / d]
            })
            .collect()
    }

    /// Total elevation (grid + reference line + banking) at node (i, j).
    fn node_z(&self, i: usize, j: usize) -> f64 {
        let nv = self.v_m.len();
        self.z_m[i * nv + j] + self.ref_z_m[i] + self.bank[i] * self.v_m[j]
    }

    /// The cell (i, j) and fractions (s along u, t along v) of (u, v); `None` outside.
    fn locate(&self, u: f64, v: f64) -> Option<(usize, usize, f64, f64)> {
        // On the road, its edges included (to rounding: 1e-9 of a section or of the width).
        let nu = self.nu();
        let g = (u - self.u0_m) / self.du_m;
        if !(g >= -1e-9 && g <= (nu - 1) as f64 + 1e-9) {
            return None;
        }
        let g = g.clamp(0.0, (nu - 1) as f64);
        let i = (g.floor() as usize).min(nu - 2);
        let vs = &self.v_m;
        let (v0, v1) = (vs[0], vs[vs.len() - 1]);
        let tol = 1e-9 * (v1 - v0);
        if !(v >= v0 - tol && v <= v1 + tol) {
            return None;
        }
        let v = v.clamp(v0, v1);
        let j = vs.partition_point(|&x| x <= v).clamp(1, vs.len() - 1) - 1;
        Some((i, j, g - i as f64, (v - vs[j]) / (vs[j + 1] - vs[j])))
    }

    /// Elevation at road coordinates (u, v): bilinear in the grid cell; `None` off the road.
    pub fn uv_to_z(&self, u: f64, v: f64) -> Option<f64> {
        let (i, j, s, t) = self.locate(u, v)?;
        let z = (1.0 - s) * ((1.0 - t) * self.node_z(i, j) + t * self.node_z(i, j + 1))
            + s * ((1.0 - t) * self.node_z(i + 1, j) + t * self.node_z(i + 1, j + 1));
        z.is_finite().then_some(z)
    }

    /// World position of road coordinates (u, v).
    pub fn uv_to_xy(&self, u: f64, v: f64) -> Option<[f64; 2]> {
        let (i, _, s, _) = self.locate(u, v.clamp(self.v_m[0], self.v_m[self.v_m.len() - 1]))?;
        let (r, m) = (self.reference_xy(), self.section_directions());
        let at = |k: usize| [r[k][0] + v * m[k][0], r[k][1] + v * m[k][1]];
        let (a, b) = (at(i), at(i + 1));
        Some([(1.0 - s) * a[0] + s * b[0], (1.0 - s) * a[1] + s * b[1]])
    }

    /// Rasterises the road onto a grid of `cell_m` cells covering it (NaN off the road). Each
    /// cell centre takes the elevation of the quad it falls in (inverse bilinear map), the
    /// highest where quads overlap.
    pub fn to_heightmap(&self, cell_m: f64, budget: Budget) -> Result<Heightmap, String> {
        if !(cell_m.is_finite() && cell_m > 0.0) {
            return Err(format!("raster cell {cell_m} m must be > 0"));
        }
        let (r, m) = (self.reference_xy(), self.section_directions());
        let (nu, nv) = (self.nu(), self.v_m.len());
        let p = |i: usize, j: usize| [r[i][0] + self.v_m[j] * m[i][0], r[i][1] + self.v_m[j] * m[i][1]];
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for i in 0..nu {
            for j in [0, nv - 1] {
                let q = p(i, j);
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
        budget.check(|| format!("the road's {} × {} raster at {cell_m} m", size[0], size[1]), (size[0] * size[1]) as u128, 8)?;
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
                    let c = [p(i, j), p(i + 1, j), p(i, j + 1), p(i + 1, j + 1)];
                    let zc = [self.node_z(i, j), self.node_z(i + 1, j), self.node_z(i, j + 1), self.node_z(i + 1, j + 1)];
                    if zc.iter().any(|z| !z.is_finite()) {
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
                                let z =
                                    (1.0 - s) * (1.0 - t) * zc[0] + s * (1.0 - t) * zc[1] + (1.0 - s) * t * zc[2] + s * t * zc[3];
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

/// Writes a road as CRG in `format` (phi, slope and banking channels, long sections at their
/// v positions). For round trips and test data.
pub fn write_crg(path: &Path, road: &CrgRoad, format: CrgFormat) -> std::io::Result<()> {
    std::fs::write(path, crg_bytes(road, format))
}

/// The bytes [`write_crg`] writes.
pub fn crg_bytes(road: &CrgRoad, format: CrgFormat) -> Vec<u8> {
    use std::fmt::Write as _;
    let nu = road.nu();
    let nv = road.v_m.len();
    let mut h = String::new();
    let _ = writeln!(h, "$CT\nCRG file written by VTI\n$\n$ROAD_CRG");
    let kv = |h: &mut String, k: &str, v: f64| {
        let _ = writeln!(h, "{k:<26}= {v:e}");
    };
    kv(&mut h, "reference_line_start_u", road.u0_m);
    kv(&mut h, "reference_line_end_u", road.u0_m + (nu - 1) as f64 * road.du_m);
    kv(&mut h, "reference_line_increment", road.du_m);
    kv(&mut h, "reference_line_start_x", road.start_xy_m[0]);
    kv(&mut h, "reference_line_start_y", road.start_xy_m[1]);
    let (refxy, last) = (road.reference_xy(), nu - 1);
    kv(&mut h, "long_section_v_right", road.v_m[0]);
    kv(&mut h, "long_section_v_left", road.v_m[nv - 1]);
    kv(&mut h, "reference_line_end_x", refxy[last][0]);
    kv(&mut h, "reference_line_end_y", refxy[last][1]);
    kv(&mut h, "reference_line_start_z", road.ref_z_m[0]);
    kv(&mut h, "reference_line_end_z", road.ref_z_m[last]);
    // The C library applies slope and banking only when the header declares them.
    kv(&mut h, "reference_line_start_s", (road.ref_z_m[1] - road.ref_z_m[0]) / road.du_m);
    kv(&mut h, "reference_line_end_s", (road.ref_z_m[last] - road.ref_z_m[last - 1]) / road.du_m);
    kv(&mut h, "reference_line_start_b", road.bank[0]);
    kv(&mut h, "reference_line_end_b", road.bank[last]);
    // OpenCRG takes the heading at the first section from here (the phi channel's first value
    // is unused).
    kv(&mut h, "reference_line_start_phi", road.phi_rad[0]);
    kv(&mut h, "reference_line_end_phi", road.phi_rad[road.phi_rad.len() - 1]);
    let _ = writeln!(h, "$\n$KD_DEFINITION\n#:{}", format.name());
    let _ = writeln!(h, "U:reference line u,m,{:e},{:e}", road.u0_m, road.du_m);
    let _ = writeln!(h, "D:reference line phi,rad\nD:reference line slope,m/m\nD:reference line banking,m/m");
    for v in &road.v_m {
        let _ = writeln!(h, "D:long section at v = {v:e},m");
    }
    let _ = writeln!(h, "$\n{}", "$".repeat(72));
    let mut records: Vec<f64> = Vec::with_capacity(nu * (nv + 3));
    for i in 0..nu {
        let (phi, slope) = if i == 0 {
            (f64::NAN, f64::NAN)
        } else {
            (road.phi_rad[i - 1], (road.ref_z_m[i] - road.ref_z_m[i - 1]) / road.du_m)
        };
        records.extend([phi, slope, road.bank[i]]);
        records.extend(&road.z_m[i * nv..(i + 1) * nv]);
    }
    let mut out = h.into_bytes();
    match format.text_layout() {
        Some((width, per_line)) => {
            let mut s = String::new();
            for rec in records.chunks(nv + 3) {
                for line in rec.chunks(per_line) {
                    for &v in line {
                        if v.is_nan() {
                            s.push_str(&"*".repeat(width));
                        } else {
                            // Scientific notation that fits the field with the most digits.
                            let digits = width - 8;
                            let _ = write!(s, "{:>width$}", format!("{v:.digits$e}"));
                        }
                    }
                    s.push('\n');
                }
            }
            out.extend(s.into_bytes());
        }
        None => {
            for v in records {
                if format == CrgFormat::Krbi {
                    out.extend((v as f32).to_be_bytes());
                } else {
                    out.extend(v.to_be_bytes());
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn road() -> CrgRoad {
        let (nu, v) = (6, vec![-1.5, -0.5, 0.0, 0.75, 1.5]);
        let z = (0..nu * v.len()).map(|k| ((k * 37 % 11) as f64 - 5.0) * 0.01).collect();
        CrgRoad {
            u0_m: 2.0,
            du_m: 0.5,
            v_m: v,
            z_m: z,
            start_xy_m: [10.0, -4.0],
            phi_rad: vec![0.3, 0.32, 0.35, 0.33, 0.3],
            ref_z_m: vec![1.0, 1.01, 1.03, 1.02, 1.0, 0.99],
            bank: vec![0.02, 0.02, 0.01, 0.0, -0.01, -0.01],
        }
    }

    #[test]
    fn round_trip_in_each_format() {
        let r = road();
        for (fmt, tol) in [(CrgFormat::Kdbi, 1e-12), (CrgFormat::Ldfi, 1e-10), (CrgFormat::Lrfi, 1e-3), (CrgFormat::Krbi, 1e-6)] {
            let back = parse_crg(Path::new("rt.crg"), &crg_bytes(&r, fmt)).unwrap_or_else(|e| panic!("{fmt:?}: {e}"));
            assert_eq!(back.v_m.len(), r.v_m.len());
            for u in [2.0, 2.3, 3.1, 4.5] {
                for v in [-1.5, -0.2, 0.6, 1.5] {
                    let (a, b) = (r.uv_to_z(u, v).unwrap(), back.uv_to_z(u, v).unwrap());
                    assert!((a - b).abs() < tol * 10.0, "{fmt:?} z({u}, {v}): {a} vs {b}");
                    let (p, q) = (r.uv_to_xy(u, v).unwrap(), back.uv_to_xy(u, v).unwrap());
                    assert!((p[0] - q[0]).abs() + (p[1] - q[1]).abs() < tol * 100.0, "{fmt:?} xy");
                }
            }
        }
    }

    #[test]
    fn straight_road_rasterises_to_its_own_bilinear_heights() {
        let mut r = road();
        r.phi_rad = vec![0.4; 5];
        let map = r.to_heightmap(0.05, Budget::default()).unwrap();
        // On a straight road every quad is a rectangle: raster cell centres carry uv_to_z exactly.
        let (c, s) = (0.4f64.cos(), 0.4f64.sin());
        let mut checked = 0;
        for (k, &h) in map.heights_m.iter().enumerate() {
            if h.is_nan() {
                continue;
            }
            let x = map.corner_m[0] + ((k % map.size[0]) as f64 + 0.5) * 0.05 - 10.0;
            let y = map.corner_m[1] + ((k / map.size[0]) as f64 + 0.5) * 0.05 + 4.0;
            let (u, v) = (2.0 + x * c + y * s, -x * s + y * c);
            match r.uv_to_z(u, v) {
                Some(z) => {
                    assert!((z - h).abs() < 1e-9, "{h} vs {z}");
                    checked += 1;
                }
                None => {
                    // The outer ring: within RING_CELLS cells of the road.
                    let (u1, v0, v1) = (r.u0_m + (r.nu() - 1) as f64 * r.du_m, r.v_m[0], r.v_m[r.v_m.len() - 1]);
                    let out = (r.u0_m - u).max(u - u1).max(v0 - v).max(v - v1);
                    assert!(out > 0.0 && out <= RING_CELLS * 0.05 + 1e-9, "a raster cell {out} m off the road");
                }
            }
        }
        // The road covers 2.5 m × 3 m.
        assert!((checked as f64 * 0.0025 - 7.5).abs() < 0.3, "{checked}");
    }

    #[test]
    fn malformed_files_are_refused_by_line() {
        let good = String::from_utf8(crg_bytes(&road(), CrgFormat::Ldfi)).unwrap();
        let cases = [
            (good.replace("#:LDFI", "#:XXXX"), "data format `XXXX`"),
            (good.replace("D:reference line banking", "D:bogus channel"), "unknown data channel `bogus channel`"),
            (good.replace("reference_line_increment  = 5e-1", "reference_line_increment  = -1"), "must be > 0"),
            (good.replace(&"$".repeat(72), "* no end"), "ends the header"),
            (good.replace("$ROAD_CRG\n", "$ROAD_CRG_MODS\n"), "modifiers"),
            (good[..good.len() - 30].to_string(), "line"),
            (good.replacen("2.000000000000e-2", "2.0000000x0000e-2", 1), "not a number"),
        ];
        for (text, expect) in cases {
            let msg = parse_crg(Path::new("bad.crg"), text.as_bytes()).map(|_| ()).expect_err(expect).to_string();
            assert!(msg.contains("bad.crg") && msg.contains(expect), "expected {expect:?} in {msg}");
        }
        let bin = crg_bytes(&road(), CrgFormat::Kdbi);
        let msg = parse_crg(Path::new("b.crg"), &bin[..bin.len() - 9]).unwrap_err().to_string();
        assert!(msg.contains("truncated"), "{msg}");
    }

    #[test]
    fn fuzzed_files_give_errors_not_panics() {
        let mut next = crate::fuzz_rng(0x853c49e6748fea9bu64);
        for fmt in [CrgFormat::Lrfi, CrgFormat::Kdbi] {
            let good = crg_bytes(&road(), fmt);
            for _ in 0..1500 {
                let mut b = good.clone();
                for _ in 0..1 + next() % 4 {
                    let i = (next() as usize) % b.len();
                    match next() % 3 {
                        0 => b[i] = next() as u8,
                        1 => b[i] = b"0123456789.-e*$=\n "[(next() % 18) as usize],
                        _ => b.truncate(i),
                    }
                    if b.is_empty() {
                        break;
                    }
                }
                if let Ok(r) = parse_crg(Path::new("f.crg"), &b) {
                    assert_eq!(r.z_m.len(), r.nu() * r.v_m.len());
                    let _ = (r.uv_to_z(2.5, 0.0), r.uv_to_xy(2.5, 0.1));
                }
            }
        }
    }
}
