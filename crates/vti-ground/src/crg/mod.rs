//! ASAM OpenCRG road surfaces (`.crg`): the text header (`$ROAD_CRG`, `$KD_DEFINITION`, …),
//! the four data formats (LRFI and LDFI text, KRBI and KDBI big-endian binary), and the
//! reference line with its heading, slope and banking.
//!
//! Geometry, as the OpenCRG C library evaluates it (checked against `pycrg`, which wraps it,
//! in `tests/crg_pycrg.rs`): the reference line is a polyline of `nu` cross sections `du`
//! apart; `phi[i]` (i ≥ 1) is the heading of the segment from section i − 1 to i, integrated
//! from the start (and, where the file gives the end x/y too, pulled onto it as the library
//! does). A cross section lies along the normal of the chord through its neighbours, over its
//! cosine with the quad's own segment ([`CrgRoad::quad_directions`]: the mitre, 1/cos(Δφ/2)
//! long, on a line of equal segments); inside a quad, position and elevation are bilinear in
//! (u, v).
//! The elevation is the grid value plus the reference line's z (integrated from the slope)
//! plus banking·v (v clipped at `long_section_v_left`, as the C library clips it). The header
//! is read as the C library reads it (checked on hand-written files in
//! `tests/crg_handwritten.rs`): `!` starts a comment anywhere, `U:` lines are ignored, a text
//! field with a character no number has is NaN (`**unused**` and blank fields are 0), text may
//! be ISO-8859-1, absent keys take the library's defaults, `$ROAD_CRG_FILE` references are
//! followed (relative names from the referencing file's folder, `$NAME` from the environment;
//! the referencing file's `$ROAD_CRG_MODS` and `$ROAD_CRG_OPTS` blocks replace the referenced
//! file's), and a `$ROAD_CRG_MODS` block is applied as the library applies it (`crg/mods.rs`).
//! A file without one is read in its own frame: OpenCRG's default modifiers (which move the
//! road's start to the origin at heading 0 and fill NaNs) are not applied. `$ROAD_CRG_OPTS`
//! (evaluation options: border modes beyond the road, search, warnings, logs) is read and has
//! no effect: VTI rasterises the road itself, and off the road the base terrain shows.

use crate::heightmap::HeightmapError;
use std::path::Path;

mod data;
mod mods;
mod raster;
mod write;

use data::read_values;

pub use raster::{inverse_bilinear, inverse_bilinear_unclamped};
pub use write::{crg_bytes, write_crg};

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
    /// The reference line's end (x, y) where the file gives it with a phi channel: the C
    /// library then pulls the integrated line onto it (see [`CrgRoad::reference_xy`]).
    pub end_xy_m: Option<[f64; 2]>,
    /// The largest v banking applies to: beyond it the banking's rise stays at its value
    /// there. The C library clips v at `long_section_v_left` (0 where absent, so a file
    /// without the key banks only its right side), m.
    pub bank_v_max_m: f64,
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

/// A `key = value` line of a header block: the key in lower case, its value, its line.
pub(crate) type Entry = (String, f64, usize);

/// A CRG file's header: the `$ROAD_CRG` keys, the data format, the data channels in their
/// order (with their lines), where the data starts and the header's number of lines; a
/// `$ROAD_CRG_FILE` reference (the name and its line) and the `$ROAD_CRG_MODS` and
/// `$ROAD_CRG_OPTS` blocks (`Some` where the file has the block, even empty).
struct Header {
    road: Vec<Entry>,
    format: Option<CrgFormat>,
    channels: Vec<(Channel, usize)>,
    data_start: Option<usize>,
    lines: usize,
    file_ref: Option<(String, usize)>,
    mods: Option<Vec<Entry>>,
    opts: Option<Vec<Entry>>,
}

impl Header {
    /// A `$ROAD_CRG` key's value (the last, where a key is given twice).
    fn get(&self, k: &str) -> Option<f64> {
        self.road.iter().rev().find(|(key, _, _)| key == k).map(|(_, v, _)| *v)
    }
}

/// How deep `$ROAD_CRG_FILE` references may nest (a guard against a file that includes itself).
pub const MAX_CRG_NESTING: usize = 8;

/// A file's header with its `$ROAD_CRG_FILE` reference followed: the file that holds the data
/// (its path and bytes) and the header to read it by — that file's, with the referencing
/// file's `$ROAD_CRG` keys over its own and the referencing file's `$ROAD_CRG_MODS` and
/// `$ROAD_CRG_OPTS` blocks in place of its own (the C library's rule: the top file's blocks
/// win, an empty block included).
fn resolve<'a>(
    path: &Path,
    bytes: std::borrow::Cow<'a, [u8]>,
    depth: usize,
) -> Result<(std::path::PathBuf, std::borrow::Cow<'a, [u8]>, Header), HeightmapError> {
    let mut h = parse_header(path, &bytes)?;
    let Some((name, line)) = h.file_ref.take() else {
        if h.data_start.is_none() {
            return Err(fail(path, None, "no `$$$$…` line ends the header (truncated file?)"));
        }
        return Ok((path.to_path_buf(), bytes, h));
    };
    if h.data_start.is_some() {
        return Err(fail(path, Some(line), "$ROAD_CRG_FILE: a file with a file reference cannot hold data of its own"));
    }
    if depth >= MAX_CRG_NESTING {
        return Err(fail(
            path,
            Some(line),
            format!("$ROAD_CRG_FILE: references nest deeper than {MAX_CRG_NESTING} files (a loop?)"),
        ));
    }
    let target = reference_path(path, line, &name)?;
    let read = std::fs::read(&target)
        .map_err(|e| fail(path, Some(line), format!("$ROAD_CRG_FILE `{name}`: cannot read {}: {e}", target.display())))?;
    let (data_path, data, mut inner) = resolve(&target, std::borrow::Cow::Owned(read), depth + 1)?;
    inner.road.extend(h.road);
    if h.mods.is_some() {
        inner.mods = h.mods;
    }
    if h.opts.is_some() {
        inner.opts = h.opts;
    }
    Ok((data_path, std::borrow::Cow::Owned(data.into_owned()), inner))
}

/// The file a `$ROAD_CRG_FILE` name refers to: `$NAME` parts replaced by the environment
/// variable (up to the next `/`), a relative path taken from the referencing file's folder.
fn reference_path(path: &Path, line: usize, name: &str) -> Result<std::path::PathBuf, HeightmapError> {
    let mut out = String::new();
    let mut rest = name;
    while let Some(k) = rest.find('$') {
        out.push_str(&rest[..k]);
        let var = &rest[k + 1..];
        let end = var.find('/').unwrap_or(var.len());
        let value = std::env::var(&var[..end]).map_err(|_| {
            fail(path, Some(line), format!("$ROAD_CRG_FILE `{name}`: the environment variable `{}` is not set", &var[..end]))
        })?;
        out.push_str(&value);
        rest = &var[end..];
    }
    out.push_str(rest);
    if out.is_empty() {
        return Err(fail(path, Some(line), "$ROAD_CRG_FILE names no file"));
    }
    let p = std::path::PathBuf::from(out);
    Ok(if p.is_relative() { path.parent().unwrap_or(Path::new(".")).join(p) } else { p })
}

/// Parses CRG bytes (see [`read_crg`]; `path` names them in errors): the header (following a
/// `$ROAD_CRG_FILE` reference), the data records, the `$ROAD_CRG_MODS` block's scaling and NaN
/// handling, the road's geometry, then the block's move to a new place.
pub fn parse_crg(path: &Path, bytes: &[u8]) -> Result<CrgRoad, HeightmapError> {
    let (path, bytes, h) = resolve(path, std::borrow::Cow::Borrowed(bytes), 0)?;
    let path = path.as_path();
    let mods = mods::Modifiers::parse(path, h.mods.as_deref().unwrap_or(&[]))?;
    let mut raw = raw_road(path, &bytes, &h)?;
    mods.scale_and_fill(path, &mut raw)?;
    let mut road = raw.build(path)?;
    mods.place(path, &mut road, raw.start_phi)?;
    Ok(road)
}

/// The road as its file gives it, before the reference line is built: what the
/// `$ROAD_CRG_MODS` scaling and NaN handling change.
pub(crate) struct RawRoad {
    pub u0: f64,
    pub du: f64,
    pub v: Vec<f64>,
    /// `nu × nv`, cross section major.
    pub z: Vec<f64>,
    pub phi: Option<Vec<f64>>,
    pub slope: Option<Vec<f64>>,
    pub bank: Option<Vec<f64>>,
    pub start_xy: [f64; 2],
    /// `reference_line_end_x` and `_y`, where both are given.
    pub end_xy: Option<[f64; 2]>,
    /// The reference line's heading at its start (`reference_line_start_phi`), rad.
    pub start_phi: f64,
    pub start_z: f64,
    /// `reference_line_end_z`, where given.
    pub end_z: Option<f64>,
    pub start_slope: Option<f64>,
    pub start_bank: f64,
    /// `long_section_v_left` (0 where absent): where the C library clips v for banking.
    pub bank_v_max: f64,
}

/// The header's channels and keys and the data records as a [`RawRoad`].
fn raw_road(path: &Path, bytes: &[u8], h: &Header) -> Result<RawRoad, HeightmapError> {
    let (get, channels) = (|k: &str| h.get(k), &h.channels);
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
    let values = read_values(path, bytes, h, u0, du)?;
    let nch = h.channels.len();
    let nu = values.len() / nch;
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
    Ok(RawRoad {
        u0,
        du,
        v,
        z,
        phi,
        slope,
        bank,
        start_xy: [get("reference_line_start_x").unwrap_or(0.0), get("reference_line_start_y").unwrap_or(0.0)],
        end_xy: get("reference_line_end_x").zip(get("reference_line_end_y")).map(|(x, y)| [x, y]),
        start_phi: get("reference_line_start_phi").unwrap_or(0.0),
        start_z: get("reference_line_start_z").unwrap_or(0.0),
        end_z: get("reference_line_end_z"),
        start_slope: get("reference_line_start_s"),
        start_bank: get("reference_line_start_b").unwrap_or(0.0),
        bank_v_max: get("long_section_v_left").unwrap_or(0.0),
    })
}

impl RawRoad {
    /// The road: its reference line from the phi, slope and banking channels or, without them,
    /// from the start values.
    fn build(&self, path: &Path) -> Result<CrgRoad, HeightmapError> {
        let nu = self.z.len() / self.v.len();
        let finite_after_first = |name: &str, ch: &Option<Vec<f64>>| -> Result<(), HeightmapError> {
            if let Some(c) = ch {
                if let Some(i) = c.iter().skip(1).position(|x| !x.is_finite()) {
                    return Err(fail(path, None, format!("{name} of record {} is not a number", i + 1)));
                }
            }
            Ok(())
        };
        finite_after_first("reference line phi", &self.phi)?;
        finite_after_first("reference line slope", &self.slope)?;
        let phi_rad: Vec<f64> = match &self.phi {
            Some(p) => p[1..].to_vec(),
            None => vec![self.start_phi; nu - 1],
        };
        let (z0, du) = (self.start_z, self.du);
        // As the C library: z is integrated only from a slope channel or a non-zero start slope
        // (otherwise the start z throughout: the end z is no ramp target); where the end z is
        // given too, integrated back from it and blended forward with weight i/(nu − 1)
        // toward that, so the line meets both ends.
        let s0 = self.start_slope.unwrap_or(0.0);
        let slope = |i: usize| self.slope.as_ref().map_or(s0, |s| s[i]);
        let ref_z_m: Vec<f64> = if self.slope.is_none() && s0 == 0.0 {
            vec![z0; nu]
        } else {
            let mut out = vec![z0; nu];
            match self.end_z {
                None => {
                    for i in 0..nu - 1 {
                        out[i + 1] = out[i] + slope(i + 1) * du;
                    }
                }
                Some(z1) => {
                    let mut back = vec![z1; nu];
                    for i in (1..nu).rev() {
                        back[i - 1] = back[i] - slope(i) * du;
                    }
                    for i in 0..nu - 2 {
                        let f = i as f64 / (nu - 1) as f64;
                        out[i + 1] = (1.0 - f) * (out[i] + slope(i + 1) * du) + f * back[i + 1];
                    }
                    out[nu - 1] = z1;
                }
            }
            out
        };
        // Without a banking channel the C library keeps the start banking (the end banking is
        // not a ramp target).
        let bank = match &self.bank {
            Some(b) => {
                if let Some(i) = b.iter().position(|x| !x.is_finite()) {
                    return Err(fail(path, None, format!("reference line banking of record {i} is not a number")));
                }
                b.clone()
            }
            None => vec![self.start_bank; nu],
        };
        Ok(CrgRoad {
            u0_m: self.u0,
            du_m: du,
            v_m: self.v.clone(),
            z_m: self.z.clone(),
            start_xy_m: self.start_xy,
            phi_rad,
            ref_z_m,
            bank,
            // (The C library pulls the line onto the end only where phi comes from a channel.)
            end_xy_m: self.end_xy.filter(|_| self.phi.is_some()),
            bank_v_max_m: self.bank_v_max,
        })
    }
}

/// A number as C's `atof` reads one: the longest prefix that is a number (`2.0+e00` is 2), as
/// the C library reads `$ROAD_CRG_MODS` and `$ROAD_CRG_OPTS` values.
fn c_number(s: &str) -> Option<f64> {
    let s = s.trim();
    (1..=s.len()).rev().filter(|&k| s.is_char_boundary(k)).find_map(|k| s[..k].parse::<f64>().ok()).filter(|v| v.is_finite())
}

/// The header: text up to and including the line of `$$$$…` (a file that only refers to
/// another by `$ROAD_CRG_FILE` may have none).
fn parse_header(path: &Path, bytes: &[u8]) -> Result<Header, HeightmapError> {
    let mut pos = 0;
    let mut line_no = 0;
    let mut block = String::new();
    let mut h = Header {
        road: Vec::new(),
        format: None,
        channels: Vec::new(),
        data_start: None,
        lines: 0,
        file_ref: None,
        mods: None,
        opts: None,
    };
    while pos < bytes.len() {
        let end = bytes[pos..].iter().position(|&b| b == b'\n').map_or(bytes.len(), |k| pos + k);
        line_no += 1;
        let raw = &bytes[pos..end];
        pos = (end + 1).min(bytes.len());
        let line = header_text(raw).ok_or_else(|| fail(path, Some(line_no), "the header is not text"))?;
        // A `!` starts a comment anywhere on a header line, as in the C library.
        let t = line.split('!').next().unwrap_or("").trim();
        if t.starts_with("$$$$") {
            h.data_start = Some(pos);
            break;
        }
        if t.is_empty() || t.starts_with('*') {
            continue;
        }
        if let Some(name) = t.strip_prefix('$') {
            let name = name.trim().to_ascii_uppercase();
            // In a file reference, an indented `$NAME/…` line is a file name with an environment
            // variable; a `$` in the first column ends the block (as in the C library).
            if block != "ROAD_CRG_FILE" || line.starts_with('$') {
                match name.as_str() {
                    "ROAD_CRG_FILE" => h.file_ref = Some((String::new(), line_no)),
                    "ROAD_CRG_MODS" => h.mods = Some(Vec::new()),
                    "ROAD_CRG_OPTS" => h.opts = Some(Vec::new()),
                    _ => {}
                }
                block = name;
                continue;
            }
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
                h.road.push((k.trim().to_ascii_lowercase(), value, line_no));
            }
            "ROAD_CRG_MODS" | "ROAD_CRG_OPTS" => {
                let what = if block == "ROAD_CRG_MODS" { "$ROAD_CRG_MODS" } else { "$ROAD_CRG_OPTS" };
                let (k, v) =
                    t.split_once('=').ok_or_else(|| fail(path, Some(line_no), format!("{what}: `{t}` is not `key = value`")))?;
                let value = c_number(v).ok_or_else(|| {
                    fail(path, Some(line_no), format!("{what}: `{}`: `{}` is not a number", k.trim(), v.trim()))
                })?;
                let list = if block == "ROAD_CRG_MODS" { &mut h.mods } else { &mut h.opts };
                list.get_or_insert_with(Vec::new).push((k.trim().to_ascii_lowercase(), value, line_no));
            }
            "ROAD_CRG_FILE" => {
                // The name, possibly split over several lines.
                if let Some((name, _)) = &mut h.file_ref {
                    name.push_str(t);
                }
            }
            "KD_DEFINITION" => {
                if let Some(f) = t.strip_prefix("#:") {
                    h.format = Some(CrgFormat::parse(f).ok_or_else(|| {
                        fail(path, Some(line_no), format!("data format `{}`: known are LRFI, LDFI, KRBI, KDBI", f.trim()))
                    })?);
                } else if t.starts_with("U:") {
                    // The independent channel (reference line u): the C library ignores it;
                    // u comes from $ROAD_CRG's start and increment.
                } else if let Some(d) = t.strip_prefix("D:") {
                    h.channels.push((channel(path, line_no, d)?, line_no));
                } else {
                    return Err(fail(path, Some(line_no), format!("`{t}` is not a channel definition")));
                }
            }
            _ => {} // $CT comments and unknown blocks
        }
    }
    h.lines = line_no;
    if h.data_start.is_some() && h.format.is_none() {
        return Err(fail(path, None, "$KD_DEFINITION has no `#:` format line"));
    }
    Ok(h)
}

/// The channel a `D:` line defines.
fn channel(path: &Path, line_no: usize, d: &str) -> Result<Channel, HeightmapError> {
    let name = d.split(',').next().unwrap_or("").trim().to_ascii_lowercase();
    Ok(if name == "reference line phi" {
        Channel::Phi
    } else if name == "reference line slope" {
        Channel::Slope
    } else if name == "reference line banking" {
        Channel::Banking
    } else if let Some(rest) = name.strip_prefix("long section at v =") {
        let v: f64 = rest
            .trim()
            .parse()
            .ok()
            .filter(|v: &f64| v.is_finite())
            .ok_or_else(|| fail(path, Some(line_no), format!("`{name}`: the v position is not a number")))?;
        Channel::Section(Some(v))
    } else if name.starts_with("long section") {
        Channel::Section(None)
    } else {
        return Err(fail(path, Some(line_no), format!("unknown data channel `{name}`")));
    })
}

impl CrgRoad {
    /// Number of cross sections.
    pub fn nu(&self) -> usize {
        self.ref_z_m.len()
    }

    /// Reference line position at each cross section: the headings integrated from the start,
    /// or, where the file gives the end too ([`CrgRoad::end_xy_m`]), as the C library computes
    /// it: integrated back from the end, then forward from the start with section i + 1
    /// weighted (i + 1)/(nu − 1) toward the backward line, so the line meets both ends.
    pub fn reference_xy(&self) -> Vec<[f64; 2]> {
        let step = |a: f64| [self.du_m * a.cos(), self.du_m * a.sin()];
        let mut p = vec![self.start_xy_m];
        for &a in &self.phi_rad {
            let ([x, y], [dx, dy]) = (*p.last().unwrap_or(&self.start_xy_m), step(a));
            p.push([x + dx, y + dy]);
        }
        if let Some(end) = self.end_xy_m {
            let n = p.len();
            let mut back = vec![end; n];
            for i in (1..n).rev() {
                let [dx, dy] = step(self.phi_rad[i - 1]);
                back[i - 1] = [back[i][0] - dx, back[i][1] - dy];
            }
            for i in 0..n - 1 {
                let f = (i + 1) as f64 / (n - 1) as f64;
                let [dx, dy] = step(self.phi_rad[i]);
                p[i + 1] = [(1.0 - f) * (p[i][0] + dx) + f * back[i + 1][0], (1.0 - f) * (p[i][1] + dy) + f * back[i + 1][1]];
            }
        }
        p
    }

    /// The lateral directions at the start and the end of each quad (segment q → q + 1 of the
    /// reference line `r`), as the C library's uv → xy builds them: the unit left normal of the
    /// chord from the point before to the point after, over its cosine with the segment's own
    /// normal (the segment's normal at the road's ends). On a line of equal segments this is
    /// the mitre of the two segments' normals, length 1/cos(Δφ/2), shared by adjacent quads.
    pub fn quad_directions(r: &[[f64; 2]]) -> Vec<[[f64; 2]; 2]> {
        let normal = |a: [f64; 2], b: [f64; 2]| {
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let l = dx.hypot(dy);
            [-dy / l, dx / l]
        };
        let over = |chord: [f64; 2], seg: [f64; 2]| {
            let d = chord[0] * seg[0] + chord[1] * seg[1];
            if d.abs() > 1e-10 {
                [chord[0] / d, chord[1] / d]
            } else {
                chord
            }
        };
        (0..r.len() - 1)
            .map(|q| {
                let seg = normal(r[q], r[q + 1]);
                let start = if q > 0 { normal(r[q - 1], r[q + 1]) } else { seg };
                let end = if q + 2 < r.len() { normal(r[q], r[q + 2]) } else { seg };
                [over(start, seg), over(end, seg)]
            })
            .collect()
    }

    /// Elevation in quad (i, j) at fractions (s along u, t along v; outside [0, 1] past the
    /// quad), as the C library evaluates it: the grid bilinear, plus the reference line's z
    /// and banking linear in u, the banking times v clipped at [`CrgRoad::bank_v_max_m`].
    /// NaN where a corner of the quad has no data.
    pub(crate) fn quad_z(&self, i: usize, j: usize, s: f64, t: f64) -> f64 {
        let nv = self.v_m.len();
        let g = |i: usize, j: usize| self.z_m[i * nv + j];
        let grid = (1.0 - s) * ((1.0 - t) * g(i, j) + t * g(i, j + 1)) + s * ((1.0 - t) * g(i + 1, j) + t * g(i + 1, j + 1));
        let lerp = |a: &[f64]| a[i] + s * (a[i + 1] - a[i]);
        let v = self.v_m[j] + t * (self.v_m[j + 1] - self.v_m[j]);
        grid + lerp(&self.ref_z_m) + lerp(&self.bank) * v.min(self.bank_v_max_m)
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
        let z = self.quad_z(i, j, s, t);
        z.is_finite().then_some(z)
    }

    /// World position of road coordinates (u, v).
    pub fn uv_to_xy(&self, u: f64, v: f64) -> Option<[f64; 2]> {
        let (i, _, s, _) = self.locate(u, v.clamp(self.v_m[0], self.v_m[self.v_m.len() - 1]))?;
        let r = self.reference_xy();
        let d = Self::quad_directions(&r)[i];
        let (a, b) = ([r[i][0] + v * d[0][0], r[i][1] + v * d[0][1]], [r[i + 1][0] + v * d[1][0], r[i + 1][1] + v * d[1][1]]);
        Some([(1.0 - s) * a[0] + s * b[0], (1.0 - s) * a[1] + s * b[1]])
    }
}

#[cfg(test)]
mod tests;
