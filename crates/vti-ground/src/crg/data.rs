//! The data records of a CRG file: the binary formats by the header's record count, the text
//! formats by fixed-width fields, each field as the C library reads it.

use super::{fail, CrgFormat, Header, MAX_CRG_VALUES};
use crate::heightmap::HeightmapError;
use std::path::Path;

/// The data records' values, record by record (`h.channels.len()` a record), checked against
/// the record count the header declares.
pub(super) fn read_values(path: &Path, bytes: &[u8], h: &Header, u0: f64, du: f64) -> Result<Vec<f64>, HeightmapError> {
    let (Some(format), Some(data_start)) = (h.format, h.data_start) else {
        return Err(fail(path, None, "no `$$$$…` line ends the header (truncated file?)"));
    };
    let nch = h.channels.len();
    let data = &bytes[data_start..];
    let declared_nu = match h.get("reference_line_end_u") {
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
        Some((width, per_line)) => read_text(path, data, h.lines, width, per_line, nch)?,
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
    Ok(values)
}

/// A text data field as the C library reads it: exactly `**unused**` is 0; a field with a
/// character that cannot be part of a number (`*`, letters other than an exponent's) is NaN;
/// a blank field is 0; otherwise the number (`None` where it is not one, e.g. `1.2.3`,
/// where the C library would read a prefix).
fn text_value(field: &str) -> Option<f64> {
    if field == "**unused**" {
        return Some(0.0);
    }
    if !field.chars().all(|c| c.is_ascii_digit() || "+-.eEdD ".contains(c)) {
        return Some(f64::NAN);
    }
    let t = field.trim();
    if t.is_empty() {
        return Some(0.0);
    }
    // (A Fortran `D` exponent is refused: C's atof would read `1.5D+02` as 1.5.)
    t.parse::<f64>().ok().filter(|v| v.is_finite())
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
            let field = &line[f * width..((f + 1) * width).min(line.len())];
            values.push(
                text_value(field)
                    .ok_or_else(|| fail(path, Some(n), format!("value {} `{}` is not a number", f + 1, field.trim())))?,
            );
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
