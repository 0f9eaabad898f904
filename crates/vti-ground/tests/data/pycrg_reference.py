"""Independent reference for VTI's OpenCRG reader (tests/crg_pycrg.rs).

Usage: python3 pycrg_reference.py OUT_DIR

Writes with pycrg (the OpenCRG C library's own writer conventions) a curved road with slope and
banking in two formats, and evaluates it with the OpenCRG C library (no modifiers, so the file's
own coordinates): OUT_DIR/ref_{KRBI,LDFI}.crg and OUT_DIR/ref_eval.csv with rows
`kind,u,v,x,y,z` (kind uv: z and x, y at road coordinates; kind xy: z at world x, y).
If OUT_DIR/vti.crg exists (written by VTI), it is evaluated too: OUT_DIR/vti_eval.csv.
"""
import math
import os
import sys

import numpy as np
import pycrg

out = sys.argv[1]
nu, du = 41, 0.25
v = np.array([-1.6, -1.2, -0.8, -0.4, 0.0, 0.3, 0.6, 1.0, 1.4, 1.8])
uu = np.arange(nu) * du
z = 0.03 * np.sin(1.3 * uu)[:, None] * np.cos(2.1 * v)[None, :] + 0.01 * v[None, :] ** 2
phi = 0.4 + 0.05 * np.arange(nu - 1) * du  # a left-hand curve, radius 20 m
slope = 0.02 * np.cos(0.5 * uu[1:])
bank = 0.015 * np.sin(0.7 * uu)
for fmt in ("KRBI", "LDFI"):
    pycrg.write(os.path.join(out, f"ref_{fmt}.crg"), z, du, v, phi, x0=5.0, y0=-3.0, z0=1.25,
                slope=slope, banking=bank, fmt=fmt)


def evaluate(path, csv):
    d = pycrg.DataSet.open(path, apply_modifiers=False)
    cp = d.create_contact_point()
    (u0, u1), (v0, v1) = d.u_range(), d.v_range()
    rows = []
    for a in np.linspace(0.0, 1.0, 23):
        for b in np.linspace(0.0, 1.0, 11):  # to the road's edges
            u, w = u0 + a * (u1 - u0), v0 + b * (v1 - v0)
            x, y = cp.uv_to_xy(u, w)
            rows.append(("uv", u, w, x, y, cp.uv_to_z(u, w)))
            # Inside the road, by construction: x, y → z through the C library's own search.
            rows.append(("xy", u, w, x, y, cp.xy_to_z(x, y)))
    with open(csv, "w") as f:
        for r in rows:
            f.write(",".join([r[0]] + [repr(float(t)) for t in r[1:]]) + "\n")


evaluate(os.path.join(out, "ref_KRBI.crg"), os.path.join(out, "ref_eval.csv"))
if os.path.exists(os.path.join(out, "vti.crg")):
    evaluate(os.path.join(out, "vti.crg"), os.path.join(out, "vti_eval.csv"))
