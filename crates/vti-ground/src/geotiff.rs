//! Single-band GeoTIFF heightmaps, read as GDAL reads them (checked against GDAL in
//! tests/geotiff_gdal.rs). The `tiff` crate decodes the TIFF (compression, tiles, predictors,
//! byte order, BigTIFF); the GeoTIFF part read here is the georeferencing — ModelPixelScaleTag
//! with ModelTiepointTag, or a ModelTransformationTag without rotation (north-up or bottom-up,
//! as GDAL writes the latter) — the raster type of the GeoKey directory ("pixel is area": the
//! tiepoint is a pixel's corner; "pixel is point": its centre, as GDAL writes
//! `AREA_OR_POINT=Point`), GDAL's no-data (compared in the sample type) and GDAL's band scale
//! and offset (GDAL_METADATA). Geographic rasters (degrees) are refused: VTI works in metres.

use crate::heightmap::{Budget, Heightmap, HeightmapError, MAX_CELLS};
use std::io::Cursor;
use std::path::Path;
use tiff::decoder::{Decoder, DecodingResult, Limits};
use tiff::tags::Tag;

fn fail(path: &Path, offset: Option<u64>, problem: impl Into<String>) -> HeightmapError {
    let problem = problem.into();
    let problem = match offset {
        Some(o) => format!("byte {o}: {problem}"),
        None => problem,
    };
    HeightmapError { path: path.to_path_buf(), line: None, problem }
}

/// Reads a single-band GeoTIFF of heights (any integer or float sample type).
pub fn read_geotiff(path: &Path, budget: Budget) -> Result<Heightmap, HeightmapError> {
    let bytes = std::fs::read(path).map_err(|e| fail(path, None, format!("cannot read: {e}")))?;
    parse_geotiff(path, &bytes, budget)
}

/// Parses GeoTIFF bytes (see [`read_geotiff`]); `path` names them in errors. A decoder panic
/// (a bug in the TIFF library on hostile input) is turned into an error too.
/// The decoded pixels, their conversion and the grid are checked against `budget` before the
/// decoder runs (a small deflated file can declare gigabytes).
pub fn parse_geotiff(path: &Path, bytes: &[u8], budget: Budget) -> Result<Heightmap, HeightmapError> {
    match std::panic::catch_unwind(|| parse_inner(path, bytes, budget)) {
        Ok(r) => r,
        Err(_) => Err(fail(path, None, "the TIFF decoder failed on this file (corrupt TIFF)")),
    }
}

fn parse_inner(path: &Path, bytes: &[u8], budget: Budget) -> Result<Heightmap, HeightmapError> {
    let tiff_err = |what: &str, e: tiff::TiffError| fail(path, None, format!("{what}: {e}"));
    let mut limits = Limits::default();
    limits.decoding_buffer_size = (MAX_CELLS * 8).min(usize::try_from(budget.bytes() / 3).unwrap_or(usize::MAX));
    let mut d = Decoder::new(Cursor::new(bytes)).map_err(|e| tiff_err("not a TIFF file", e))?.with_limits(limits);
    let (w, h) = d.dimensions().map_err(|e| tiff_err("image size", e))?;
    let (nx, ny) = (w as usize, h as usize);
    if nx == 0 || ny == 0 || nx.saturating_mul(ny) > MAX_CELLS {
        return Err(fail(path, None, format!("{nx} × {ny} pixels: need at least 1 and at most {MAX_CELLS}")));
    }
    // Decoded samples (up to 8 bytes), their f64 copy and the grid.
    budget.check(|| format!("a {nx} × {ny} pixel image"), (nx * ny) as u128, 24).map_err(|e| fail(path, None, e.to_string()))?;
    match d.colortype().map_err(|e| tiff_err("colour type", e))? {
        tiff::ColorType::Gray(_) => {}
        other => return Err(fail(path, None, format!("a heightmap has one band (grey); this file is {other:?}"))),
    }
    let keys = geo_keys(&mut d).map_err(|e| fail(path, None, e.to_string()))?;
    if let Some(2) = geo_key(&keys, 1024) {
        let crs = geo_key(&keys, 2048).map_or(String::new(), |c| format!(", EPSG:{c}"));
        return Err(fail(
            path,
            None,
            format!("geographic coordinates (GTModelTypeGeoKey = 2{crs}: degrees, not metres): reproject it to a projected CRS first, e.g. `gdalwarp -t_srs EPSG:32632 in.tif out.tif`"),
        ));
    }
    let half = match raster_type(&keys).map_err(|e| fail(path, None, e))? {
        RasterType::Area => 0.0,
        RasterType::Point => 0.5,
    };
    let grid = georeference(&mut d, half, ny).map_err(|e| fail(path, None, e.to_string()))?;
    let nodata = match d.find_tag(Tag::GdalNodata) {
        Ok(Some(v)) => {
            let s = v.into_string().map_err(|e| tiff_err("GDAL_NODATA (42113)", e))?;
            let s = s.trim_matches(char::from(0)).trim();
            Some(parse_nodata(s).ok_or_else(|| fail(path, None, format!("GDAL_NODATA (42113): `{s}` is not a number")))?)
        }
        Ok(None) => None,
        Err(e) => return Err(tiff_err("GDAL_NODATA (42113)", e)),
    };
    let (scale, offset) = match d.find_tag(Tag::Unknown(GDAL_METADATA)) {
        Ok(Some(v)) => gdal_scale_offset(&v.into_string().map_err(|e| tiff_err("GDAL_METADATA (42112)", e))?)
            .map_err(|e| fail(path, None, format!("GDAL_METADATA (42112): {e}")))?,
        Ok(None) => (1.0, 0.0),
        Err(e) => return Err(tiff_err("GDAL_METADATA (42112)", e)),
    };
    let data = d.read_image().map_err(|e| tiff_err("pixel data", e))?;
    // No-data is compared in the sample type, as GDAL does: "-3.4e38" in the tag is the f32
    // -3.4028235e38 of a float32 raster, never equal to any f64 sample converted from it.
    let (values, nodata): (Vec<f64>, Option<f64>) = match data {
        DecodingResult::U8(v) => {
            (v.into_iter().map(f64::from).collect(), nodata.and_then(|n| integral(n, u8::MIN as f64, u8::MAX as f64)))
        }
        DecodingResult::U16(v) => {
            (v.into_iter().map(f64::from).collect(), nodata.and_then(|n| integral(n, u16::MIN as f64, u16::MAX as f64)))
        }
        DecodingResult::U32(v) => {
            (v.into_iter().map(f64::from).collect(), nodata.and_then(|n| integral(n, u32::MIN as f64, u32::MAX as f64)))
        }
        DecodingResult::U64(v) => {
            (v.into_iter().map(|x| x as f64).collect(), nodata.and_then(|n| integral(n, u64::MIN as f64, u64::MAX as f64)))
        }
        DecodingResult::I8(v) => {
            (v.into_iter().map(f64::from).collect(), nodata.and_then(|n| integral(n, i8::MIN as f64, i8::MAX as f64)))
        }
        DecodingResult::I16(v) => {
            (v.into_iter().map(f64::from).collect(), nodata.and_then(|n| integral(n, i16::MIN as f64, i16::MAX as f64)))
        }
        DecodingResult::I32(v) => {
            (v.into_iter().map(f64::from).collect(), nodata.and_then(|n| integral(n, i32::MIN as f64, i32::MAX as f64)))
        }
        DecodingResult::I64(v) => {
            (v.into_iter().map(|x| x as f64).collect(), nodata.and_then(|n| integral(n, i64::MIN as f64, i64::MAX as f64)))
        }
        DecodingResult::F16(v) => (v.into_iter().map(f64::from).collect(), nodata.map(|n| n as f32 as f64)),
        DecodingResult::F32(v) => (v.into_iter().map(f64::from).collect(), nodata.map(|n| n as f32 as f64)),
        DecodingResult::F64(v) => (v, nodata),
    };
    if values.len() != nx * ny {
        return Err(fail(path, None, format!("{} samples for {nx} × {ny} pixels (more than one band?)", values.len())));
    }
    let mut heights = vec![f64::NAN; nx * ny];
    for (r, row) in values.chunks(nx).enumerate() {
        let j = if grid.north_up { ny - 1 - r } else { r }; // TIFF rows run from raster row 0
        for (i, &v) in row.iter().enumerate() {
            let missing = !v.is_finite() || nodata.is_some_and(|n| n == v);
            heights[j * nx + i] = if missing { f64::NAN } else { v * scale + offset };
        }
    }
    Ok(Heightmap { corner_m: [grid.west, grid.south], cell_m: grid.cell, size: [nx, ny], heights_m: heights })
}

/// GDAL's metadata tag (XML: band scale and offset among others).
const GDAL_METADATA: u16 = 42112;

/// GDAL_NODATA text as a number ("nan", "inf" and "-inf" too).
fn parse_nodata(s: &str) -> Option<f64> {
    match s.to_ascii_lowercase().as_str() {
        "nan" => Some(f64::NAN),
        "inf" | "+inf" => Some(f64::INFINITY),
        "-inf" => Some(f64::NEG_INFINITY),
        t => t.parse().ok(),
    }
}

/// The no-data value in an integer sample type of range [lo, hi], where it is one (else no
/// sample matches it).
fn integral(n: f64, lo: f64, hi: f64) -> Option<f64> {
    (n.fract() == 0.0 && (lo..=hi).contains(&n)).then_some(n)
}

/// The band scale and offset of GDAL_METADATA (`<Item name="SCALE" sample="0" role="scale">`);
/// (1, 0) where it names none.
fn gdal_scale_offset(xml: &str) -> Result<(f64, f64), String> {
    let item = |role: &str| -> Result<Option<f64>, String> {
        let Some(at) = xml.find(&format!("role=\"{role}\"")) else { return Ok(None) };
        let open = xml[..at].rfind("<Item").ok_or("an Item without its start")?;
        let tag = &xml[open..at];
        if tag.contains("sample=") && !tag.contains("sample=\"0\"") {
            return Err(format!("a {role} for a band other than the first"));
        }
        let rest = &xml[at..];
        let (a, b) = (rest.find('>').ok_or("an unterminated Item")? + 1, rest.find("</Item>").ok_or("an unterminated Item")?);
        let text = rest[a..b].trim();
        text.parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .map(Some)
            .ok_or_else(|| format!("the band {role} `{text}` is not a finite number"))
    };
    Ok((item("scale")?.unwrap_or(1.0), item("offset")?.unwrap_or(0.0)))
}

/// Where the grid lies: its south-west corner, its square cell, and whether raster row 0 is
/// the northern one.
#[derive(Debug, Clone, Copy)]
struct Grid {
    west: f64,
    south: f64,
    cell: f64,
    north_up: bool,
}

/// The grid of the georeferencing tags: ModelTransformationTag (as GDAL writes bottom-up or
/// rotated rasters; rotation and shear refused), else ModelPixelScaleTag and ModelTiepointTag.
/// `half` is ½ for PixelIsPoint (integer raster coordinates are pixel centres), else 0.
fn georeference<R: std::io::Read + std::io::Seek>(d: &mut Decoder<R>, half: f64, ny: usize) -> Result<Grid, String> {
    let mut f64s = |tag: Tag, what: &str| -> Result<Option<Vec<f64>>, String> {
        match d.find_tag(tag) {
            Ok(Some(v)) => v.into_f64_vec().map(Some).map_err(|e| format!("{what}: {e}")),
            Ok(None) => Ok(None),
            Err(e) => Err(format!("{what}: {e}")),
        }
    };
    let square = |sx: f64, sy: f64| -> Result<f64, String> {
        if !(sx.is_finite() && sx > 0.0 && sy.is_finite() && sy > 0.0) {
            return Err(format!("pixel size ({sx}, {sy}) must be finite and > 0 (columns running east)"));
        }
        if (sx - sy).abs() > 1e-9 * sx {
            return Err(format!("pixels must be square; they are {sx} × {sy} (resample with `gdalwarp -tr`)"));
        }
        Ok(sx)
    };
    if let Some(m) = f64s(Tag::ModelTransformationTag, "ModelTransformationTag (34264)")? {
        if m.len() < 8 || m.iter().any(|v| !v.is_finite()) {
            return Err(format!("ModelTransformationTag (34264) holds {} values (need 16 finite)", m.len()));
        }
        // X = m0·I + m1·J + m3, Y = m4·I + m5·J + m7.
        if m[1] != 0.0 || m[4] != 0.0 {
            return Err(format!(
                "a rotated or sheared raster (ModelTransformationTag (34264) rotation terms {}, {}): resample it north-up first, e.g. `gdalwarp in.tif out.tif`",
                m[1], m[4]
            ));
        }
        let cell = square(m[0], m[5].abs())?;
        let (x0, y0) = (m[3] - half * m[0], m[7] - half * m[5]);
        let north_up = m[5] < 0.0;
        let south = if north_up { y0 + ny as f64 * m[5] } else { y0 };
        return Ok(Grid { west: x0, south, cell, north_up });
    }
    let no_geo = "not georeferenced (neither ModelTransformationTag (34264) nor ModelPixelScaleTag (33550) with ModelTiepointTag (33922)), so not a GeoTIFF heightmap";
    let scale = f64s(Tag::ModelPixelScaleTag, "ModelPixelScaleTag (33550)")?.ok_or(no_geo)?;
    let tie = f64s(Tag::ModelTiepointTag, "ModelTiepointTag (33922)")?.ok_or(no_geo)?;
    if scale.len() < 2 || tie.len() < 6 {
        return Err(format!("pixel scale has {} values (need 3), tiepoint {} (need 6)", scale.len(), tie.len()));
    }
    let cell = square(scale[0], scale[1])?;
    let [ti, tj, _, tx, ty, _] = [tie[0], tie[1], tie[2], tie[3], tie[4], tie[5]];
    if ![ti, tj, tx, ty].iter().all(|v| v.is_finite()) {
        return Err("the tiepoint is not finite".into());
    }
    // Raster (I, J) → model (X, Y): X = tx + (I − ti)·sx, Y = ty − (J − tj)·sy; J grows south.
    // PixelIsArea: integer (I, J) is a pixel's outer corner; PixelIsPoint: its centre, so the
    // corner of the grid lies half a pixel further out.
    let west = tx - (ti + half) * cell;
    let north = ty + (tj + half) * cell;
    Ok(Grid { west, south: north - ny as f64 * cell, cell, north_up: true })
}

/// The keys of the GeoKey directory (34735): header (version, revision, minor, key count), then
/// four u16 per key (id, location, count, value). Empty when the file has none.
fn geo_keys<R: std::io::Read + std::io::Seek>(d: &mut Decoder<R>) -> Result<Vec<[u16; 4]>, String> {
    let Some(v) = d.find_tag(Tag::GeoKeyDirectoryTag).map_err(|e| format!("GeoKeyDirectoryTag (34735): {e}"))? else {
        return Ok(Vec::new());
    };
    let keys = v.into_u16_vec().map_err(|e| format!("GeoKeyDirectoryTag (34735): {e}"))?;
    let n = keys.get(3).copied().unwrap_or(0) as usize;
    if keys.len() < 4 + 4 * n {
        return Err(format!("GeoKeyDirectoryTag (34735) declares {n} keys but holds {} values", keys.len()));
    }
    Ok(keys[4..4 + 4 * n].chunks_exact(4).map(|k| [k[0], k[1], k[2], k[3]]).collect())
}

/// A short key stored in place (location 0), if present.
fn geo_key(keys: &[[u16; 4]], id: u16) -> Option<u16> {
    keys.iter().find(|k| k[0] == id && k[1] == 0).map(|k| k[3])
}

/// What integer raster coordinates stand for (GeoTIFF's GTRasterTypeGeoKey, 1025).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RasterType {
    /// 1, the default: a pixel's corner.
    Area,
    /// 2: a pixel's centre.
    Point,
}

/// The GTRasterTypeGeoKey (1025) of the GeoKey directory; absent: PixelIsArea.
fn raster_type(keys: &[[u16; 4]]) -> Result<RasterType, String> {
    match keys.iter().find(|k| k[0] == 1025) {
        None | Some([_, 0, _, 1]) => Ok(RasterType::Area),
        Some([_, 0, _, 2]) => Ok(RasterType::Point),
        Some([_, 0, _, other]) => Err(format!("GTRasterTypeGeoKey (1025) = {other}: 1 (PixelIsArea) or 2 (PixelIsPoint)")),
        Some([_, loc, _, _]) => Err(format!("GTRasterTypeGeoKey (1025) stored in tag {loc}: it is a short stored in place")),
    }
}

/// Writes a heightmap as a single-band float32 GeoTIFF (NaN cells are written as NaN and
/// declared as GDAL no-data).
pub fn write_geotiff(path: &Path, h: &Heightmap) -> Result<(), HeightmapError> {
    let bytes = geotiff_bytes(h).map_err(|e| fail(path, None, format!("encoding: {e}")))?;
    std::fs::write(path, bytes).map_err(|e| fail(path, None, format!("cannot write: {e}")))
}

/// The bytes [`write_geotiff`] writes (PixelIsArea).
pub fn geotiff_bytes(h: &Heightmap) -> Result<Vec<u8>, tiff::TiffError> {
    geotiff_bytes_as(h, RasterType::Area)
}

/// The bytes of `h` as a GeoTIFF of the given raster type: PixelIsPoint puts the tiepoint on
/// the first pixel's centre, as GDAL does for `AREA_OR_POINT=Point`.
pub fn geotiff_bytes_as(h: &Heightmap, raster: RasterType) -> Result<Vec<u8>, tiff::TiffError> {
    let [nx, ny] = h.size;
    let mut data = Vec::with_capacity(nx * ny);
    for r in 0..ny {
        let j = ny - 1 - r;
        data.extend(h.heights_m[j * nx..(j + 1) * nx].iter().map(|&v| v as f32));
    }
    let north = h.corner_m[1] + ny as f64 * h.cell_m;
    let mut out = Cursor::new(Vec::new());
    {
        let mut enc = tiff::encoder::TiffEncoder::new(&mut out)?;
        let mut img = enc.new_image::<tiff::encoder::colortype::Gray32Float>(nx as u32, ny as u32)?;
        img.encoder().write_tag(Tag::ModelPixelScaleTag, &[h.cell_m, h.cell_m, 0.0][..])?;
        let (half, code) = match raster {
            RasterType::Area => (0.0, 1u16),
            RasterType::Point => (0.5 * h.cell_m, 2),
        };
        img.encoder().write_tag(Tag::ModelTiepointTag, &[0.0, 0.0, 0.0, h.corner_m[0] + half, north - half, 0.0][..])?;
        // GeoKeyDirectory: version 1.1.0, 2 keys: GTModelType = projected (1),
        // GTRasterType = PixelIsArea (1) or PixelIsPoint (2).
        img.encoder().write_tag(Tag::GeoKeyDirectoryTag, &[1u16, 1, 0, 2, 1024, 0, 1, 1, 1025, 0, 1, code][..])?;
        img.encoder().write_tag(Tag::GdalNodata, "nan")?;
        img.write_data(&data)?;
    }
    Ok(out.into_inner())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gdal_metadata_gives_the_first_bands_scale_and_offset() {
        let xml = "<GDALMetadata>\n  <Item name=\"OFFSET\" sample=\"0\" role=\"offset\">-5</Item>\n  <Item name=\"SCALE\" sample=\"0\" role=\"scale\">0.5</Item>\n</GDALMetadata>";
        assert_eq!(gdal_scale_offset(xml), Ok((0.5, -5.0)));
        assert_eq!(gdal_scale_offset("<GDALMetadata><Item name=\"AREA_OR_POINT\">Area</Item></GDALMetadata>"), Ok((1.0, 0.0)));
        let other = "<GDALMetadata><Item name=\"SCALE\" sample=\"1\" role=\"scale\">2</Item></GDALMetadata>";
        assert!(gdal_scale_offset(other).unwrap_err().contains("other than the first"));
        let bad = "<GDALMetadata><Item name=\"SCALE\" sample=\"0\" role=\"scale\">x</Item></GDALMetadata>";
        assert!(gdal_scale_offset(bad).unwrap_err().contains("`x`"));
        assert_eq!(parse_nodata("-3.4e+38"), Some(-3.4e38));
        assert!(parse_nodata("nan").unwrap().is_nan());
        assert_eq!(integral(-9999.0, i16::MIN as f64, i16::MAX as f64), Some(-9999.0));
        assert_eq!(integral(-9999.0, 0.0, 255.0), None, "out of the sample type's range: matches nothing");
        assert_eq!(integral(0.5, 0.0, 255.0), None);
    }

    fn sample() -> Heightmap {
        let (nx, ny) = (7, 5);
        let heights = (0..nx * ny).map(|k| if k == 9 { f64::NAN } else { (k as f32 * 0.37 - 3.0) as f64 }).collect();
        Heightmap { corner_m: [512_000.25, 6_000_100.5], cell_m: 0.5, size: [nx, ny], heights_m: heights }
    }

    #[test]
    fn a_pixel_is_point_raster_is_placed_half_a_pixel_out_and_other_raster_types_are_refused() {
        let h = sample();
        let point = geotiff_bytes_as(&h, RasterType::Point).unwrap();
        let back = parse_geotiff(Path::new("p.tif"), &point, Budget::default()).unwrap();
        assert_eq!(back.corner_m, h.corner_m, "the same grid, whichever raster type names it");
        // The same bytes with the raster type key patched to 3 are refused by name.
        let key = [0x01u8, 0x04, 0, 0, 1, 0, 2, 0]; // 1025, location 0, count 1, value 2 (LE)
        let at = point.windows(key.len()).position(|w| w == key).expect("the raster type key");
        let mut bad = point.clone();
        bad[at + 6] = 3;
        let msg = parse_geotiff(Path::new("bad.tif"), &bad, Budget::default()).unwrap_err().to_string();
        assert!(msg.contains("GTRasterTypeGeoKey") && msg.contains("= 3"), "{msg}");
    }

    #[test]
    fn round_trip_keeps_heights_georeference_and_no_data() {
        let h = sample();
        let back = parse_geotiff(Path::new("rt.tif"), &geotiff_bytes(&h).unwrap(), Budget::default()).unwrap();
        assert_eq!((back.size, back.cell_m, back.corner_m), (h.size, h.cell_m, h.corner_m));
        for (a, b) in h.heights_m.iter().zip(&back.heights_m) {
            assert!(a == b || (a.is_nan() && b.is_nan()), "{a} vs {b}");
        }
        // South row first in memory: the centre of cell (5, 3) reads that cell's height.
        assert_eq!(back.height(512_000.25 + 2.75, 6_000_100.5 + 1.75), Some(h.heights_m[3 * 7 + 5]));
    }

    #[test]
    fn plain_and_multiband_tiffs_are_refused_by_name() {
        let mut out = Cursor::new(Vec::new());
        tiff::encoder::TiffEncoder::new(&mut out)
            .unwrap()
            .write_image::<tiff::encoder::colortype::Gray32Float>(2, 2, &[1.0, 2.0, 3.0, 4.0])
            .unwrap();
        let msg = parse_geotiff(Path::new("plain.tif"), out.get_ref(), Budget::default()).unwrap_err().to_string();
        assert!(msg.contains("plain.tif") && msg.contains("ModelPixelScaleTag"), "{msg}");
        let mut out = Cursor::new(Vec::new());
        tiff::encoder::TiffEncoder::new(&mut out)
            .unwrap()
            .write_image::<tiff::encoder::colortype::RGB8>(1, 1, &[1, 2, 3])
            .unwrap();
        let msg = parse_geotiff(Path::new("rgb.tif"), out.get_ref(), Budget::default()).unwrap_err().to_string();
        assert!(msg.contains("one band"), "{msg}");
        let msg = parse_geotiff(Path::new("x.tif"), b"P6 not a tiff", Budget::default()).unwrap_err().to_string();
        assert!(msg.contains("not a TIFF"), "{msg}");
    }

    #[test]
    fn truncated_and_mutated_files_give_errors_not_panics() {
        let good = geotiff_bytes(&sample()).unwrap();
        for cut in 0..good.len() {
            assert!(
                parse_geotiff(Path::new("t.tif"), &good[..cut], Budget::default()).is_err(),
                "truncated at {cut} was accepted"
            );
        }
        let mut next = crate::fuzz_rng(0x2545f4914f6cdd1du64);
        for _ in 0..2000 {
            let mut b = good.clone();
            for _ in 0..1 + next() % 4 {
                let i = (next() as usize) % b.len();
                b[i] = next() as u8;
            }
            if let Ok(h) = parse_geotiff(Path::new("m.tif"), &b, Budget::default()) {
                assert_eq!(h.heights_m.len(), h.size[0] * h.size[1]);
            }
        }
    }
}
