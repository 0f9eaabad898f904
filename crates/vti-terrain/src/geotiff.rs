//! Single-band GeoTIFF heightmaps (the `tiff` crate decodes the TIFF; the GeoTIFF part read
//! here is the georeferencing: `ModelPixelScaleTag` and `ModelTiepointTag`, with square,
//! north-up pixels, the raster type of the GeoKey directory — "pixel is area" (the tiepoint is
//! a pixel's corner) or "pixel is point" (its centre, as GDAL writes `AREA_OR_POINT=Point`) —
//! and GDAL's no-data tag).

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
    budget.check(|| format!("a {nx} × {ny} pixel image"), (nx * ny) as u128, 24).map_err(|e| fail(path, None, e))?;
    match d.colortype().map_err(|e| tiff_err("colour type", e))? {
        tiff::ColorType::Gray(_) => {}
        other => return Err(fail(path, None, format!("a heightmap has one band (grey); this file is {other:?}"))),
    }
    let scale = d
        .find_tag(Tag::ModelPixelScaleTag)
        .map_err(|e| tiff_err("ModelPixelScaleTag (33550)", e))?
        .ok_or_else(|| fail(path, None, "no ModelPixelScaleTag (33550): not georeferenced, so not a GeoTIFF heightmap"))?
        .into_f64_vec()
        .map_err(|e| tiff_err("ModelPixelScaleTag (33550)", e))?;
    let tie = d
        .find_tag(Tag::ModelTiepointTag)
        .map_err(|e| tiff_err("ModelTiepointTag (33922)", e))?
        .ok_or_else(|| fail(path, None, "no ModelTiepointTag (33922): not georeferenced, so not a GeoTIFF heightmap"))?
        .into_f64_vec()
        .map_err(|e| tiff_err("ModelTiepointTag (33922)", e))?;
    if d.find_tag(Tag::ModelTransformationTag).ok().flatten().is_some() {
        return Err(fail(path, None, "ModelTransformationTag (34264): rotated or sheared rasters are not supported"));
    }
    if scale.len() < 2 || tie.len() < 6 {
        return Err(fail(
            path,
            None,
            format!("pixel scale has {} values (need 3), tiepoint {} (need 6)", scale.len(), tie.len()),
        ));
    }
    let (sx, sy) = (scale[0], scale[1]);
    if !(sx.is_finite() && sx > 0.0 && sy.is_finite() && sy > 0.0) {
        return Err(fail(path, None, format!("pixel scale ({sx}, {sy}) must be finite and > 0")));
    }
    if (sx - sy).abs() > 1e-9 * sx {
        return Err(fail(path, None, format!("pixels must be square; scale is {sx} × {sy}")));
    }
    let [ti, tj, _, tx, ty, _] = [tie[0], tie[1], tie[2], tie[3], tie[4], tie[5]];
    if ![ti, tj, tx, ty].iter().all(|v| v.is_finite()) {
        return Err(fail(path, None, "the tiepoint is not finite"));
    }
    // Raster (I, J) → model (X, Y): X = tx + (I − ti)·sx, Y = ty − (J − tj)·sy; J grows south.
    // PixelIsArea: integer (I, J) is a pixel's outer corner; PixelIsPoint: its centre, so the
    // corner of the grid lies half a pixel further out.
    let half = match raster_type(&mut d).map_err(|e| fail(path, None, e))? {
        RasterType::Area => 0.0,
        RasterType::Point => 0.5,
    };
    let west = tx - (ti + half) * sx;
    let north = ty + (tj + half) * sy;
    let south = north - ny as f64 * sy;
    let nodata = match d.find_tag(Tag::GdalNodata) {
        Ok(Some(v)) => {
            let s = v.into_string().map_err(|e| tiff_err("GDAL_NODATA (42113)", e))?;
            let s = s.trim_matches(char::from(0)).trim();
            Some(s.parse::<f64>().map_err(|_| fail(path, None, format!("GDAL_NODATA (42113): `{s}` is not a number")))?)
        }
        Ok(None) => None,
        Err(e) => return Err(tiff_err("GDAL_NODATA (42113)", e)),
    };
    let data = d.read_image().map_err(|e| tiff_err("pixel data", e))?;
    let values: Vec<f64> = match data {
        DecodingResult::U8(v) => v.into_iter().map(f64::from).collect(),
        DecodingResult::U16(v) => v.into_iter().map(f64::from).collect(),
        DecodingResult::U32(v) => v.into_iter().map(f64::from).collect(),
        DecodingResult::U64(v) => v.into_iter().map(|x| x as f64).collect(),
        DecodingResult::I8(v) => v.into_iter().map(f64::from).collect(),
        DecodingResult::I16(v) => v.into_iter().map(f64::from).collect(),
        DecodingResult::I32(v) => v.into_iter().map(f64::from).collect(),
        DecodingResult::I64(v) => v.into_iter().map(|x| x as f64).collect(),
        DecodingResult::F16(v) => v.into_iter().map(f64::from).collect(),
        DecodingResult::F32(v) => v.into_iter().map(f64::from).collect(),
        DecodingResult::F64(v) => v,
    };
    if values.len() != nx * ny {
        return Err(fail(path, None, format!("{} samples for {nx} × {ny} pixels (more than one band?)", values.len())));
    }
    let mut heights = vec![f64::NAN; nx * ny];
    for (r, row) in values.chunks(nx).enumerate() {
        let j = ny - 1 - r; // TIFF rows run north to south
        for (i, &v) in row.iter().enumerate() {
            heights[j * nx + i] = if v.is_finite() && nodata != Some(v) { v } else { f64::NAN };
        }
    }
    Ok(Heightmap { corner_m: [west, south], cell_m: sx, size: [nx, ny], heights_m: heights })
}

/// What integer raster coordinates stand for (GeoTIFF's GTRasterTypeGeoKey, 1025).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RasterType {
    /// 1, the default: a pixel's corner.
    Area,
    /// 2: a pixel's centre.
    Point,
}

/// The GTRasterTypeGeoKey of the GeoKey directory (34735): header (version, revision, minor,
/// key count), then four u16 per key (id, location, count, value); absent: PixelIsArea.
fn raster_type<R: std::io::Read + std::io::Seek>(d: &mut Decoder<R>) -> Result<RasterType, String> {
    let Some(v) = d.find_tag(Tag::GeoKeyDirectoryTag).map_err(|e| format!("GeoKeyDirectoryTag (34735): {e}"))? else {
        return Ok(RasterType::Area);
    };
    let keys = v.into_u16_vec().map_err(|e| format!("GeoKeyDirectoryTag (34735): {e}"))?;
    let n = keys.get(3).copied().unwrap_or(0) as usize;
    if keys.len() < 4 + 4 * n {
        return Err(format!("GeoKeyDirectoryTag (34735) declares {n} keys but holds {} values", keys.len()));
    }
    for k in keys[4..4 + 4 * n].chunks_exact(4) {
        if k[0] == 1025 {
            return match (k[1], k[3]) {
                (0, 1) => Ok(RasterType::Area),
                (0, 2) => Ok(RasterType::Point),
                (0, other) => Err(format!("GTRasterTypeGeoKey (1025) = {other}: 1 (PixelIsArea) or 2 (PixelIsPoint)")),
                (loc, _) => Err(format!("GTRasterTypeGeoKey (1025) stored in tag {loc}: it is a short stored in place")),
            };
        }
    }
    Ok(RasterType::Area)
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
