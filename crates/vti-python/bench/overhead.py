#!/usr/bin/env python3
"""The Python client's per-tick cost against the Rust client's, same run.

Each client drives the scripted wheel of `vti_client::scripted` (a 6 x 6-point footprint) for
--ticks lock-step ticks against a fresh daemon on a small terrain, so the tick round trip
(state -> patch -> contacts -> energy) is client, bus and a small soil step: `vti drive` (Rust)
and this package. The Rust and Python runs send the same messages, so their soil energies must agree (to
`vti drive`'s printed 1 mJ); the script checks that. Runs alternate, --rounds times; medians are reported.

    python3 crates/vti-python/bench/overhead.py --ticks 3000 --rounds 3
"""

import argparse
import math
import re
import statistics
import subprocess
import sys
import time

import numpy as np

import vti

CONFIG = """lock_step_min_wheels = 1
checkpoint_every_s = 0.0
stats_period_s = 1000.0
backend = "cpu"
threads = 1
[terrain]
columns = [40, 40]
layers = 8
influence_radius_m = 0.3
"""
SIDE, FOOT, TRAVEL, PERIOD, DT, LOAD = 6, 0.12, 0.4, 200.0, 0.05, 2000.0


def scripted(tick, x0, y0):
    """vti_client::scripted: the wheel state's arguments and the contact arrays at `tick`."""
    phase = 2 * math.pi * tick / PERIOD
    cx, cy = x0 + TRAVEL * 0.5 * (1.0 - math.cos(phase)), y0
    speed = TRAVEL * 0.5 * 2 * math.pi / (PERIOD * DT) * math.sin(phase)
    pitch = FOOT / SIDE
    a, b = np.arange(SIDE * SIDE) % SIDE, np.arange(SIDE * SIDE) // SIDE
    ramp = min((tick + 1) / 20.0, 1.0)
    f = np.float32(LOAD * ramp / (SIDE * SIDE))
    pos = np.column_stack([cx - FOOT / 2 + (a + 0.5) * pitch, cy - FOOT / 2 + (b + 0.5) * pitch, np.zeros(SIDE * SIDE)])
    force = np.tile(np.array([np.float32(-0.2) * f, 0.0, -f], dtype=np.float64), (SIDE * SIDE, 1))
    area = np.full(SIDE * SIDE, float(np.float32(pitch * pitch)))
    slip = np.tile([0.05, 0.0], (SIDE * SIDE, 1))
    state = dict(position_m=(cx, cy, 0.3), radius_m=0.3, width_m=0.2, linear_velocity_m_s=(speed, 0.0, 0.0),
                 angular_velocity_rad_s=(0.0, speed / 0.3, 0.0), sim_time_s=tick * DT)
    return state, (pos, force, area, slip)


def python_run(instance, ticks):
    rtt = []
    with vti.Client(instance, "bench-python", 20.0) as c:
        r = c.register()
        w, start = r.wheel_id, r.start_tick
        energy = 0.0
        for k in range(start, start + ticks):
            state, (pos, force, area, slip) = scripted(k, 0.3, 0.5)
            t0 = time.perf_counter()
            c.send_state(w, k, **state)
            c.wait_patch(w, k)
            c.send_contacts(w, k, pos, force, area, slip)
            energy = c.wait_energy(w, k).energy_total_j
            rtt.append((time.perf_counter() - t0) * 1e6)
        c.release(w)
    return statistics.median(rtt), float(np.percentile(rtt, 99)), energy


def rust_run(vti_bin, instance, ticks):
    out = subprocess.run([str(vti_bin), "drive", "--instance", instance, "--ticks", str(ticks), "--x0", "0.3", "--y0", "0.5"],
                         check=True, capture_output=True, text=True, timeout=600).stdout
    m = re.search(r"soil energy total ([0-9.]+) J, tick round trip p50 ([0-9.]+) µs, p99 ([0-9.]+) µs", out)
    if not m:
        sys.exit(f"overhead.py: cannot read vti drive's summary: {out}")
    return float(m.group(2)), float(m.group(3)), float(m.group(1))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ticks", type=int, default=3000)
    ap.add_argument("--rounds", type=int, default=3)
    a = ap.parse_args()
    vti_bin = vti.find_vti()
    rows = {"rust": [], "python": []}
    for r in range(a.rounds):
        with vti.Daemon(CONFIG, vti_bin=vti_bin) as d:
            d.client("probe", 20.0).close()
            rows["rust"].append(rust_run(vti_bin, d.instance, a.ticks))
        with vti.Daemon(CONFIG, vti_bin=vti_bin) as d:
            d.client("probe", 20.0).close()
            rows["python"].append(python_run(d.instance, a.ticks))
        print(f"round {r + 1}: rust p50 {rows['rust'][-1][0]:.0f} µs, python p50 {rows['python'][-1][0]:.1f} µs", flush=True)
    same = all(abs(p[2] - q[2]) <= 5e-4 * max(abs(p[2]), 1.0) for p, q in zip(rows["rust"], rows["python"]))
    rust50 = statistics.median(r[0] for r in rows["rust"])
    py50 = statistics.median(r[0] for r in rows["python"])
    rust99 = statistics.median(r[1] for r in rows["rust"])
    py99 = statistics.median(r[1] for r in rows["python"])
    print(f"{a.ticks} ticks x {a.rounds} rounds, one wheel, 36 contact points, terrain 40 x 40 x 8:")
    print(f"  Rust client (vti drive):  p50 {rust50:7.1f} µs   p99 {rust99:7.1f} µs")
    print(f"  Python package (vti):     p50 {py50:7.1f} µs   p99 {py99:7.1f} µs   ({py50 / rust50:.2f}x the Rust p50, "
          f"+{py50 - rust50:.1f} µs a tick)")
    print(f"  soil energy Rust {rows['rust'][0][2]:.3f} J, Python {rows['python'][0][2]:.3f} J: "
          f"{'the same run' if same else 'DIFFERENT'}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
