"""Evaluates OpenCRG files with the OpenCRG C library (pycrg, no modifiers: the file's own
coordinates) for tests/crg_handwritten.rs.

Usage: python3 pycrg_eval.py [--modifiers] FILE.crg...   For each FILE writes FILE.csv: a
first row `range,u0,u1,v0,v1`, then rows `uv,u,v,x,y,z` on a 21 x 7 grid inside the road.
With `--modifiers` the files after it are read with their $ROAD_CRG_MODS block applied.
"""
import sys

import numpy as np
import pycrg

modifiers = False
for path in sys.argv[1:]:
    if path == "--modifiers":
        modifiers = True
        continue
    d = pycrg.DataSet.open(path, apply_modifiers=modifiers)
    cp = d.create_contact_point()
    (u0, u1), (v0, v1) = d.u_range(), d.v_range()
    rows = [f"range,{u0!r},{u1!r},{v0!r},{v1!r}"]
    for u in np.linspace(u0, u1, 21):
        for v in np.linspace(v0 + 0.01 * (v1 - v0), v1 - 0.01 * (v1 - v0), 7):
            x, y = cp.uv_to_xy(u, v)
            rows.append(",".join(["uv"] + [repr(float(t)) for t in (u, v, x, y, cp.uv_to_z(u, v))]))
    with open(path + ".csv", "w") as f:
        f.write("\n".join(rows) + "\n")
