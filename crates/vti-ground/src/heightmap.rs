//! Base heightmaps from files: ESRI ASCII grid (`.asc`, here), GeoTIFF ([`crate::geotiff`]),
//! OpenCRG ([`crate::crg`]) and OpenFlight ([`crate::openflight`]); [`read_any`] picks by
//! extension. Readers refuse malformed input with an error that names the file, the line or
//! byte offset, and the problem — never a panic.

use std::fmt;
use std::path::{Path, PathBuf};

/// A regular grid of heights: cell (i, j) has its centre at
/// (x0 + (i + ½)·cell, y0 + (j + ½)·cell); row j = 0 is the southernmost.
#[derive(Debug, Clone, PartialEq)]
pub struct Heightmap {
    /// World (x, y) of the lower-left corner of the lower-left cell, m.
    pub corner_m: [f64; 2],
    /// Cell size, m.
    pub cell_m: f64,
    /// Cells along x and y.
    pub size: [usize; 2],
    /// Heights, row-major from south to north, m. NaN where the file had no data.
    pub heights_m: Vec<f64>,
}

/// Why a heightmap could not be read.
#[derive(Debug, Clone, PartialEq)]
pub struct HeightmapError {
    pub path: PathBuf,
    /// 1-based line, when the problem is on one.
    pub line: Option<usize>,
    pub problem: String,
}

impl fmt::Display for HeightmapError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(l) => write!(f, "{}:{l}: {}", self.path.display(), self.problem),
            None => write!(f, "{}: {}", self.path.display(), self.problem),
        }
    }
}

impl std::error::Error for HeightmapError {}

/// Most cells a heightmap may have (a guard against hostile headers).
pub const MAX_CELLS: usize = 200_000_000;

pub use vti_terrain::{Budget, BudgetError};

impl Heightmap {
    /// Height at world (x, y), bilinear between cell centres (clamped at the outer half cells);
    /// `None` outside the grid or next to a no-data cell.
    pub fn height(&self, x: f64, y: f64) -> Option<f64> {
        let [nx, ny] = self.size;
        let gu = (x - self.corner_m[0]) / self.cell_m;
        let gv = (y - self.corner_m[1]) / self.cell_m;
        if !(gu >= 0.0 && gv >= 0.0 && gu <= nx as f64 && gv <= ny as f64) {
            return None;
        }
        let (i0, i1, wx) = vti_terrain::stencil::axis(gu - 0.5, nx);
        let (j0, j1, wy) = vti_terrain::stencil::axis(gv - 0.5, ny);
        let h = |i: usize, j: usize| self.heights_m[j * nx + i];
        let z =
            h(i0, j0) * (1.0 - wx) * (1.0 - wy) + h(i1, j0) * wx * (1.0 - wy) + h(i0, j1) * (1.0 - wx) * wy + h(i1, j1) * wx * wy;
        z.is_finite().then_some(z)
    }
}

/// Reads a heightmap in the format its extension names (`.asc`, `.tif`/`.tiff`, `.crg`,
/// `.flt`); formats that are not grids are rasterised at `raster_cell_m`.
/// Every allocation that follows from the file's contents is checked against `budget` first.
pub fn read_any(path: &Path, raster_cell_m: f64, budget: Budget) -> Result<Heightmap, HeightmapError> {
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    let raster = |r: Result<Heightmap, String>| r.map_err(|e| fail(path, None, e));
    match ext.as_str() {
        "asc" => read_esri_ascii(path, budget),
        "tif" | "tiff" => crate::geotiff::read_geotiff(path, budget),
        "crg" => raster(crate::crg::read_crg(path)?.to_heightmap(raster_cell_m, budget)),
        "flt" => raster(crate::openflight::read_openflight(path)?.to_heightmap(raster_cell_m, budget)),
        other => Err(fail(path, None, format!("unknown heightmap extension `.{other}`: use .asc, .tif, .crg or .flt"))),
    }
}

fn fail(path: &Path, line: Option<usize>, problem: impl Into<String>) -> HeightmapError {
    HeightmapError { path: path.to_path_buf(), line, problem: problem.into() }
}

/// Reads an ESRI ASCII grid: header lines `ncols`, `nrows`, `xllcorner`|`xllcenter`,
/// `yllcorner`|`yllcenter`, `cellsize`, optional `NODATA_value`, then `nrows` × `ncols`
/// numbers as one stream, row after row from the northernmost (as GDAL reads them: a row may
/// wrap over several lines).
pub fn read_esri_ascii(path: &Path, budget: Budget) -> Result<Heightmap, HeightmapError> {
    let bytes = std::fs::read(path).map_err(|e| fail(path, None, format!("cannot read: {e}")))?;
    let text = std::str::from_utf8(&bytes).map_err(|e| fail(path, None, format!("not a text file ({e})")))?;
    parse_esri_ascii(path, text, budget)
}

/// Parses ESRI ASCII grid text (see [`read_esri_ascii`]); `path` names it in errors.
pub fn parse_esri_ascii(path: &Path, text: &str, budget: Budget) -> Result<Heightmap, HeightmapError> {
    let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l)).filter(|(_, l)| !l.trim().is_empty()).peekable();
    let (mut ncols, mut nrows, mut cell) = (None, None, None);
    let (mut x, mut y, mut centre) = (None, None, (false, false));
    let mut nodata = None;
    while let Some(&(n, l)) = lines.peek() {
        let mut parts = l.split_whitespace();
        let key = parts.next().unwrap_or("").to_ascii_lowercase();
        if key.parse::<f64>().is_ok() || key.starts_with('-') {
            break; // first data row
        }
        let value = parts.next().ok_or_else(|| fail(path, Some(n), format!("header `{key}` has no value")))?;
        if parts.next().is_some() {
            return Err(fail(path, Some(n), format!("header `{key}` has more than one value")));
        }
        let num = |what: &str| {
            value.parse::<f64>().map_err(|_| fail(path, Some(n), format!("header `{what}`: `{value}` is not a number")))
        };
        match key.as_str() {
            "ncols" | "nrows" => {
                let v = value
                    .parse::<usize>()
                    .map_err(|_| fail(path, Some(n), format!("header `{key}`: `{value}` is not a positive whole number")))?;
                if v == 0 {
                    return Err(fail(path, Some(n), format!("header `{key}` is 0")));
                }
                if key == "ncols" {
                    ncols = Some(v)
                } else {
                    nrows = Some(v)
                }
            }
            "xllcorner" | "xllcenter" => {
                x = Some(num(&key)?);
                centre.0 = key == "xllcenter";
            }
            "yllcorner" | "yllcenter" => {
                y = Some(num(&key)?);
                centre.1 = key == "yllcenter";
            }
            "cellsize" => cell = Some(num("cellsize")?),
            "nodata_value" => nodata = Some(num("NODATA_value")?),
            other => return Err(fail(path, Some(n), format!("unknown header `{other}`"))),
        }
        lines.next();
    }
    let need = |v: Option<f64>, what: &str| v.ok_or_else(|| fail(path, None, format!("header `{what}` is missing")));
    let nx = ncols.ok_or_else(|| fail(path, None, "header `ncols` is missing"))?;
    let ny = nrows.ok_or_else(|| fail(path, None, "header `nrows` is missing"))?;
    let cell = need(cell, "cellsize")?;
    if !(cell.is_finite() && cell > 0.0) {
        return Err(fail(path, None, format!("cellsize {cell} must be a finite number > 0")));
    }
    let (mut x0, mut y0) = (need(x, "xllcorner")?, need(y, "yllcorner")?);
    if !(x0.is_finite() && y0.is_finite()) {
        return Err(fail(path, None, "the lower-left corner is not finite"));
    }
    if centre.0 {
        x0 -= 0.5 * cell;
    }
    if centre.1 {
        y0 -= 0.5 * cell;
    }
    if nx.checked_mul(ny).is_none_or(|c| c > MAX_CELLS) {
        return Err(fail(path, None, format!("{nx} × {ny} cells is more than the {MAX_CELLS} this reader takes")));
    }
    // Each value takes at least two bytes of text ("0 "): a header that declares more values
    // than the file can hold is refused before anything is allocated for them.
    if (nx * ny) as u128 > (text.len() as u128).div_ceil(2) {
        return Err(fail(
            path,
            None,
            format!("the header declares {nx} × {ny} values, more than a file of {} bytes can hold (truncated?)", text.len()),
        ));
    }
    budget.check(|| format!("a {nx} × {ny} grid"), (nx * ny) as u128, 8).map_err(|e| fail(path, None, e.to_string()))?;
    let mut heights = vec![f64::NAN; nx * ny];
    // The values are one stream, row after row from the north (as GDAL reads them): a writer
    // may wrap a row over several lines or run rows together.
    let total = nx * ny;
    let mut k = 0;
    for (n, l) in lines {
        for tok in l.split_whitespace() {
            if k == total {
                return Err(fail(
                    path,
                    Some(n),
                    format!("too many values: the header declares {nx} × {ny} = {total}, and this line has more"),
                ));
            }
            let v: f64 = tok.parse().map_err(|_| fail(path, Some(n), format!("`{tok}` is not a number")))?;
            if !v.is_finite() {
                return Err(fail(path, Some(n), format!("`{tok}` is not a finite height")));
            }
            let j = ny - 1 - k / nx; // the file's first row is the northernmost
            heights[j * nx + k % nx] = if nodata == Some(v) { f64::NAN } else { v };
            k += 1;
        }
    }
    if k < total {
        return Err(fail(
            path,
            None,
            format!("only {k} of the {total} values the header declares ({nx} × {ny}): {} full rows (truncated file?)", k / nx),
        ));
    }
    Ok(Heightmap { corner_m: [x0, y0], cell_m: cell, size: [nx, ny], heights_m: heights })
}

/// Writes an ESRI ASCII grid (NODATA −9999 for NaN cells).
pub fn write_esri_ascii(path: &Path, h: &Heightmap) -> std::io::Result<()> {
    use std::fmt::Write as _;
    let [nx, ny] = h.size;
    let mut s = format!(
        "ncols {nx}\nnrows {ny}\nxllcorner {}\nyllcorner {}\ncellsize {}\nNODATA_value -9999\n",
        h.corner_m[0], h.corner_m[1], h.cell_m
    );
    for j in (0..ny).rev() {
        let row: Vec<String> = (0..nx)
            .map(|i| h.heights_m[j * nx + i])
            .map(|v| if v.is_finite() { format!("{v}") } else { "-9999".into() })
            .collect();
        let _ = writeln!(s, "{}", row.join(" "));
    }
    std::fs::write(path, s)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p() -> &'static Path {
        Path::new("test.asc")
    }

    #[test]
    fn parses_corner_and_centre_headers_north_row_first() {
        let t = "ncols 3\nnrows 2\nxllcorner 10\nyllcorner 20\ncellsize 0.5\nNODATA_value -9999\n1 2 3\n4 5 -9999\n";
        let h = parse_esri_ascii(p(), t, Budget::default()).unwrap();
        assert_eq!((h.size, h.corner_m, h.cell_m), ([3, 2], [10.0, 20.0], 0.5));
        // The southern row comes last in the file; its NODATA cell is NaN.
        assert_eq!(&h.heights_m[..2], &[4.0, 5.0]);
        assert!(h.heights_m[2].is_nan());
        assert_eq!(&h.heights_m[3..], &[1.0, 2.0, 3.0]);
        let c = parse_esri_ascii(
            p(),
            &t.replace("xllcorner 10", "xllcenter 10.25").replace("yllcorner 20", "yllcenter 20.25"),
            Budget::default(),
        )
        .unwrap();
        assert_eq!(c.corner_m, [10.0, 20.0]);
        // The values are one stream: rows wrapped at another width read the same.
        let wrapped = parse_esri_ascii(p(), &t.replace("1 2 3\n4 5 -9999\n", "1 2\n3 4\n5\n-9999\n"), Budget::default()).unwrap();
        assert_eq!(wrapped.heights_m[..2], h.heights_m[..2]);
        assert_eq!(wrapped.heights_m[3..], h.heights_m[3..]);
        assert!(wrapped.heights_m[2].is_nan());
    }

    #[test]
    fn bilinear_between_cell_centres_reproduces_a_plane() {
        let (nx, ny) = (6, 5);
        let f = |x: f64, y: f64| 1.0 + 0.1 * x - 0.2 * y;
        let heights = (0..ny).flat_map(|j| (0..nx).map(move |i| f((i as f64 + 0.5) * 0.5, (j as f64 + 0.5) * 0.5))).collect();
        let h = Heightmap { corner_m: [0.0, 0.0], cell_m: 0.5, size: [nx, ny], heights_m: heights };
        for &(x, y) in &[(0.3, 0.3), (1.1, 0.9), (2.7, 2.2)] {
            assert!((h.height(x, y).unwrap() - f(x, y)).abs() < 1e-12);
        }
        assert!(h.height(-0.1, 1.0).is_none() && h.height(1.0, 2.6).is_none());
    }

    #[test]
    fn round_trip_through_a_file() {
        let d = std::env::temp_dir().join(format!("vti-asc-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let path = d.join("rt.asc");
        let h = Heightmap {
            corner_m: [-3.5, 7.25],
            cell_m: 0.125,
            size: [4, 3],
            heights_m: vec![0.1, -2.5, 3.0, 1e-3, 5.0, 6.125, f64::NAN, 8.0, 9.0, 10.0, 11.0, 12.5],
        };
        write_esri_ascii(&path, &h).unwrap();
        let back = read_esri_ascii(&path, Budget::default()).unwrap();
        assert_eq!((back.corner_m, back.cell_m, back.size), (h.corner_m, h.cell_m, h.size));
        for (a, b) in h.heights_m.iter().zip(&back.heights_m) {
            assert!(a == b || (a.is_nan() && b.is_nan()), "{a} vs {b}");
        }
    }

    #[test]
    fn malformed_files_are_refused_with_line_and_problem() {
        let good = "ncols 2\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2\n3 4\n";
        let cases: [(&str, &str); 10] = [
            (
                "ncols 2\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2\n",
                "only 2 of the 4 values the header declares (2 × 2): 1 full rows",
            ),
            ("ncols 2\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2\n3\n", "only 3 of the 4 values"),
            ("ncols 2\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 x\n3 4\n", "test.asc:6: `x` is not a number"),
            ("ncols 2\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize -1\n1 2\n3 4\n", "cellsize -1"),
            ("ncols 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2\n", "`nrows` is missing"),
            ("ncols 2\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\nfoo 3\n1 2\n3 4\n", "unknown header `foo`"),
            ("ncols 99999999\nnrows 99999999\nxllcorner 0\nyllcorner 0\ncellsize 1\n1\n", "more than the"),
            (
                "ncols 2\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2 5\n3 4\n",
                "test.asc:7: too many values: the header declares 2 × 2 = 4",
            ),
            (
                "ncols 2\nnrows 1\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2\n3 4\n",
                "test.asc:7: too many values: the header declares 2 × 1 = 2",
            ),
            ("ncols 2\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 inf\n3 4\n", "not a finite height"),
        ];
        assert!(parse_esri_ascii(p(), good, Budget::default()).is_ok());
        for (text, expect) in cases {
            let msg = parse_esri_ascii(p(), text, Budget::default()).unwrap_err().to_string();
            assert!(msg.contains(expect), "expected {expect:?} in {msg:?}");
        }
    }

    #[test]
    fn garbage_never_panics() {
        // A small deterministic fuzz: random bytes and mutations of a good file.
        let good = b"ncols 3\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2 3\n4 5 6\n".to_vec();
        let mut next = crate::fuzz_rng(0x9e3779b97f4a7c15u64);
        for _ in 0..3000 {
            let mut b = good.clone();
            for _ in 0..(next() % 6) {
                if b.is_empty() {
                    break;
                }
                let i = (next() as usize) % b.len();
                match next() % 3 {
                    0 => b[i] = (next() % 128) as u8,
                    1 => {
                        b.remove(i);
                    }
                    _ => b.truncate(i.max(1)),
                }
            }
            let text = String::from_utf8_lossy(&b);
            let _ = parse_esri_ascii(p(), &text, Budget::default());
        }
    }
}
