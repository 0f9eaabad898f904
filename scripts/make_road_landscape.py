#!/usr/bin/env python3
"""Writes the sample data of config/road-on-landscape.toml (pure Python, deterministic):

- config/data/sample-landscape.asc: 20 x 14 m of rolling hills at 0.2 m cells (ESRI ASCII);
- config/data/sample-curved-road.crg: an OpenCRG road laid into it, 14 m along a left curve of
  12 m radius, 3 m wide, its surface 5 cm above the ground at its centre line with a 3 cm crown,
  and a 0.5 x 0.5 m hole (NaN cells, where the landscape shows: a pothole).

Usage: python3 scripts/make_road_landscape.py [OUT_DIR]   (default config/data)
"""
import math
import os
import sys

out = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..", "config", "data")


def landscape(x, y):
    """The hills, m."""
    return 0.4 * math.sin(2 * math.pi * x / 16) * math.cos(2 * math.pi * y / 12) + 0.03 * x


cell, ncols, nrows = 0.2, 100, 70
with open(os.path.join(out, "sample-landscape.asc"), "w") as f:
    f.write(f"ncols {ncols}\nnrows {nrows}\nxllcorner 0\nyllcorner 0\ncellsize {cell}\nNODATA_value -9999\n")
    for r in range(nrows):
        y = (nrows - 1 - r + 0.5) * cell  # the first row is the northernmost
        f.write(" ".join(f"{landscape((c + 0.5) * cell, y):.5f}" for c in range(ncols)) + "\n")

# The road: cross sections du apart; phi[i] is the heading of the segment from section i-1 to i.
du, nu, radius = 0.25, 57, 12.0
v = [-1.5 + 0.25 * j for j in range(13)]
start, phi0 = (2.0, 3.0), 0.2
phi = [phi0 + i * du / radius for i in range(nu)]
xy = [start]
for i in range(1, nu):
    x, y = xy[-1]
    xy.append((x + du * math.cos(phi[i]), y + du * math.sin(phi[i])))


def hole(u, w):
    return 6.75 <= u <= 7.25 and 0.25 <= w <= 0.75


records = []
for i in range(nu):
    centre = landscape(*xy[i]) + 0.05
    row = [phi[i]] + [float("nan") if hole(i * du, w) else centre - 0.03 * (w / 1.5) ** 2 for w in v]
    records.append(row)

with open(os.path.join(out, "sample-curved-road.crg"), "w") as f:
    f.write("$CT\nA curved road laid into the sample landscape (scripts/make_road_landscape.py).\n$\n")
    f.write("$ROAD_CRG\n")
    for k, val in [
        ("reference_line_start_u", 0.0),
        ("reference_line_end_u", (nu - 1) * du),
        ("reference_line_increment", du),
        ("reference_line_start_x", start[0]),
        ("reference_line_start_y", start[1]),
        ("reference_line_start_phi", phi0),
        ("long_section_v_right", v[0]),
        ("long_section_v_left", v[-1]),
        ("long_section_v_increment", 0.25),
    ]:
        f.write(f"{k:<26}= {val!r}\n")
    f.write("$\n$KD_DEFINITION\n#:LDFI\nD:reference line phi,rad\n")
    f.write("".join(f"D:long section at v = {w:.3f},m\n" for w in v))
    f.write("$\n" + "$" * 72 + "\n")
    for row in records:
        fields = ["*" * 20 if math.isnan(x) else f"{x:20.12e}" for x in row]
        for k in range(0, len(fields), 4):
            f.write("".join(fields[k:k + 4]) + "\n")
