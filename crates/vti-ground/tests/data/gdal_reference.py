"""Writes GeoTIFF heightmaps with GDAL (through rasterio's bundled GDAL) for the GeoTIFF
reader's cross-check, one file per feature: the same 6 x 4 grid as PixelIsArea and with
AREA_OR_POINT=Point; float32 no-data as GDAL writes it ("-3.4e+38", and the f32 value's own
digits); int16 no-data, deflated and tiled; uint16 with a band scale and offset, LZW with a
horizontal predictor; a bottom-up raster (GDAL writes a ModelTransformationTag); big-endian
BigTIFF float64. Then two files VTI must refuse: geographic (EPSG:4326) and rotated.

centres.csv: for every pixel of the readable files, its centre (x, y) and its height as GDAL
reports them (rasterio's xy(), which follows GDAL's geotransform; masked no-data as nan; the
band scale and offset applied as GDAL's metadata defines them). refused.csv: file, and a phrase
the refusal must contain.

Usage: gdal_reference.py OUT_DIR
"""
import sys
from pathlib import Path

import numpy as np
import rasterio
from rasterio.transform import Affine, from_origin

out = Path(sys.argv[1])
out.mkdir(parents=True, exist_ok=True)
nx, ny, cell = 6, 4, 0.5
west, north = 512000.25, 6000102.5
z = (np.arange(nx * ny, dtype=np.float32).reshape(ny, nx) * 0.25 - 1.0)  # row 0 is north
north_up = from_origin(west, north, cell, cell)


def write(name, data, dtype, transform=north_up, crs="EPSG:32632", tags=None, scale=None, offset=None, **options):
    with rasterio.open(out / name, "w", driver="GTiff", width=nx, height=ny, count=1, dtype=dtype, crs=crs,
                       transform=transform, **options) as ds:
        if tags:
            ds.update_tags(**tags)
        if scale is not None:
            ds.scales, ds.offsets = (scale,), (offset,)
        ds.write(data.astype(dtype), 1)


masked = z.copy()
masked[1, 2] = masked[3, 5] = np.float32(-3.4e38)
counts = (np.arange(nx * ny).reshape(ny, nx) * 3 + 40).astype(np.uint16)
ints = (np.arange(nx * ny).reshape(ny, nx) * 7 - 50).astype(np.int16)
ints[0, 0] = ints[2, 3] = -9999
readable = {
    # For a PixelIsPoint raster GDAL's geotransform still names the outer corner; it writes
    # the tiepoint on the first pixel's centre and sets GTRasterTypeGeoKey = 2.
    "area.tif": dict(data=z, dtype="float32", tags={"AREA_OR_POINT": "Area"}),
    "point.tif": dict(data=z, dtype="float32", tags={"AREA_OR_POINT": "Point"}),
    "nodata_text.tif": dict(data=masked, dtype="float32", nodata=-3.4e38),  # the tag reads "-3.4e+38"
    "nodata_f32.tif": dict(data=masked, dtype="float32", nodata=float(np.float32(-3.4e38))),
    "nodata_i16_deflate_tiled.tif": dict(data=ints, dtype="int16", nodata=-9999, compress="deflate", tiled=True,
                                         blockxsize=16, blockysize=16),
    "scaled_u16_lzw.tif": dict(data=counts, dtype="uint16", scale=0.5, offset=-5.0, compress="lzw", predictor=2),
    "bottom_up.tif": dict(data=z[::-1], dtype="float32", transform=Affine(cell, 0, west, 0, cell, north - ny * cell)),
    "bigtiff_be_f64.tif": dict(data=z.astype(np.float64) + 0.125, dtype="float64", BIGTIFF="YES", ENDIANNESS="BIG"),
}
refused = {
    "geographic.tif": (dict(data=z, dtype="float32", crs="EPSG:4326", transform=from_origin(10.0, 50.0, 1e-4, 1e-4)),
                       "geographic coordinates"),
    "rotated.tif": (dict(data=z, dtype="float32", transform=Affine.rotation(10) * north_up), "rotated or sheared"),
}
rows = []
for name, spec in readable.items():
    write(name, **spec)
    with rasterio.open(out / name) as ds:
        if "tags" in spec:
            assert ds.tags().get("AREA_OR_POINT") == spec["tags"]["AREA_OR_POINT"], ds.tags()
        band = ds.read(1, masked=True)
        mask = np.ma.getmaskarray(band)
        scale, offset = ds.scales[0], ds.offsets[0]
        for r in range(ny):
            for c in range(nx):
                x, y = ds.xy(r, c)  # the pixel's centre
                v = "nan" if mask[r, c] else repr(float(band[r, c]) * scale + offset)
                rows.append(f"{name},{float(x)!r},{float(y)!r},{v}")
for name, (spec, phrase) in refused.items():
    write(name, **spec)
(out / "centres.csv").write_text("\n".join(rows) + "\n")
(out / "refused.csv").write_text("".join(f"{name},{phrase}\n" for name, (_, phrase) in refused.items()))
