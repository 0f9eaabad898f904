"""Writes GeoTIFF heightmaps with GDAL (through rasterio's bundled GDAL) for the GeoTIFF
reader's cross-check: the same 6 x 4 grid once as PixelIsArea and once with
AREA_OR_POINT=Point, and a CSV of the world (x, y) of every pixel centre and its value as
GDAL itself reports them (rasterio's xy(), which follows GDAL's geotransform).

Usage: gdal_reference.py OUT_DIR
"""
import sys
from pathlib import Path

import numpy as np
import rasterio
from rasterio.transform import from_origin

out = Path(sys.argv[1])
out.mkdir(parents=True, exist_ok=True)
nx, ny, cell = 6, 4, 0.5
west, north = 512000.25, 6000102.5
z = (np.arange(nx * ny, dtype=np.float32).reshape(ny, nx) * 0.25 - 1.0)  # row 0 is north
rows = []
for name, point in [("area.tif", False), ("point.tif", True)]:
    # For a PixelIsPoint raster GDAL's geotransform still names the outer corner; it writes
    # the tiepoint on the first pixel's centre and sets GTRasterTypeGeoKey = 2.
    tags = {"AREA_OR_POINT": "Point" if point else "Area"}
    with rasterio.open(out / name, "w", driver="GTiff", width=nx, height=ny, count=1, dtype="float32",
                       crs="EPSG:32632", transform=from_origin(west, north, cell, cell)) as ds:
        ds.update_tags(**tags)
        ds.write(z, 1)
    with rasterio.open(out / name) as ds:
        assert ds.tags().get("AREA_OR_POINT") == tags["AREA_OR_POINT"], ds.tags()
        band = ds.read(1)
        for r in range(ny):
            for c in range(nx):
                x, y = ds.xy(r, c)  # the pixel's centre
                rows.append(f"{name},{float(x)!r},{float(y)!r},{float(band[r, c])!r}")
(out / "centres.csv").write_text("\n".join(rows) + "\n")
