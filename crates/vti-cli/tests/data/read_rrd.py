"""Reads a Rerun recording with the rerun-sdk Python package and prints, as JSON, what
crates/vti-cli/tests/record.rs checks: per entity the ticks it was logged at, every value of a
scalar series in tick order, and the value of each component at its last tick (meshes and
point sets as counts, tensors as shape and data; floats as the integers of their f64 bits).

    python3 read_rrd.py FILE.rrd
"""

import json
import struct
import sys

import rerun as rr
from rerun.experimental import RrdReader

SKIP = {"rerun.controls.RowId", "log_time", "tick", "sim_time"}


def bits(x):
    """The f64's bits as an integer: JSON readers need not parse decimals exactly."""
    return int.from_bytes(struct.pack("<d", x), "little")


def summarise(name, value):
    if value is None:
        return None
    if name.startswith("Tensor:"):
        t = value[0]
        return {"shape": t["shape"], "names": t["names"], "data_bits": [bits(x) for x in t["buffer"]]}
    if name.startswith("Scalars:"):
        return value[0]
    if name == "Arrows3D:vectors":
        return {"count": len(value), "longest": max((sum(c * c for c in v) ** 0.5 for v in value), default=0.0)}
    if isinstance(value, list):
        return {"count": len(value)}
    return value


def main(path):
    out = {"rerun_sdk": rr.__version__, "entities": {}}
    for chunk in RrdReader(path).store().stream():
        if chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        names = batch.schema.names
        if "tick" not in names:
            continue
        ticks = batch.column("tick").to_pylist()
        e = out["entities"].setdefault(chunk.entity_path, {"ticks": [], "last": {}, "last_tick": -1})
        e["ticks"].extend(ticks)
        for n in names:
            if n in SKIP:
                continue
            col = batch.column(n).to_pylist()
            if n.startswith("Scalars:"):
                e.setdefault("values", []).extend((t, v[0]) for t, v in zip(ticks, col) if v is not None)
            for t, v in zip(ticks, col):
                if v is not None and t >= e["last"].get(n, (-1, None))[0]:
                    e["last"][n] = (t, v)
    for e in out["entities"].values():
        e["ticks"].sort()
        if "values" in e:
            e["values_bits"] = [bits(v) for t, v in sorted(e["values"])]
            del e["values"]
        e["last"] = {n: summarise(n, v) for n, (t, v) in e["last"].items()}
        e["last_tick"] = e["ticks"][-1] if e["ticks"] else -1
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    main(sys.argv[1])
