#!/usr/bin/env python3
"""A doStep of the wheel FMU against a direct client tick, same daemon settings, same run.

Both drive the rigid lugged tire, pressed 3 cm into the soil and spinning in place, for --ticks
lock-step ticks against a fresh daemon on a small terrain: (1) the `vti` Python package
(send_state, wait_patch, RigidTire.contact, send_tire_contacts, wait_energy) and (2) the FMI 3.0
FMU under fmpy (setFloat64 of the 13 inputs, fmi3DoStep, getFloat64 of the outputs), which runs
the same Rust client and tire behind the C API. Both must end with the same spindle force
(checked). Runs alternate, --rounds times; medians of the per-tick times are reported.

    cargo build --release -p vti-cli -p vti-fmu && pip install fmpy==0.3.32
    VTI_BIN=target/release/vti python3 crates/vti-fmu/bench/overhead.py --ticks 2000 --rounds 3
"""

import argparse
import math
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi3 import FMU3Slave

import vti

CONFIG = """dt_s = 0.05
lock_step_min_wheels = 1
checkpoint_every_s = 0.0
stats_period_s = 1000.0
backend = "cpu"
threads = 1
[terrain]
columns = [48, 24]
layers = 10
origin_m = [0.0, -0.3048]
influence_radius_m = 0.3
"""
DT, X, Z, OMEGA = 0.05, 0.6, 0.625 - 0.03, 0.5
INPUTS = ["pos_x", "pos_y", "pos_z", "q_w", "q_x", "q_y", "q_z", "v_x", "v_y", "v_z", "omega_x", "omega_y", "omega_z"]
OUTPUTS = ["F_x", "F_y", "F_z", "M_x", "M_y", "M_z", "sinkage", "slip", "patch_length", "energy"]


def pose(k):
    spin = OMEGA * DT * (k + 1)
    return (X, 0.0, Z), (math.cos(0.5 * spin), 0.0, math.sin(0.5 * spin), 0.0), spin


def direct_run(instance, ticks):
    tire, params = vti.RigidTire(), vti.TractionParams()
    dt_us, fz = [], 0.0
    with vti.Client(instance, "bench-direct", 20.0) as c:
        r = c.register()
        w = r.wheel_id
        for k in range(r.start_tick, r.start_tick + ticks):
            centre, q, spin = pose(k)
            t0 = time.perf_counter()
            c.send_state(w, k, centre, tire.outer_radius_m, tire.width_m, orientation_wxyz=q,
                         angular_velocity_rad_s=(0.0, OMEGA, 0.0), sim_time_s=k * DT)
            patch = c.wait_patch(w, k)
            f = tire.contact(params, patch, centre, (0.0, 0.0, 0.0), spin, OMEGA, DT)
            c.send_tire_contacts(w, k, f)
            c.wait_energy(w, k)
            dt_us.append((time.perf_counter() - t0) * 1e6)
            fz = f.spindle_force_n[2]
        c.release(w)
    return dt_us, fz


def fmu_run(unzipdir, md, instance, ticks):
    fmu = FMU3Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier="vti_wheel", instanceName="bench-fmu")
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu.instantiate()
    fmu.setString([vr["instance"]], [instance])
    fmu.enterInitializationMode(startTime=0.0)
    fmu.exitInitializationMode()
    ins, outs = [vr[n] for n in INPUTS], [vr[n] for n in OUTPUTS]
    total_us, step_us, fz = [], [], 0.0
    for k in range(ticks):
        centre, q, _ = pose(k)
        t0 = time.perf_counter()
        fmu.setFloat64(ins, [*centre, *q, 0.0, 0.0, 0.0, 0.0, OMEGA, 0.0])
        t1 = time.perf_counter()
        fmu.doStep(currentCommunicationPoint=k * DT, communicationStepSize=DT)
        t2 = time.perf_counter()
        out = fmu.getFloat64(outs)
        total_us.append((time.perf_counter() - t0) * 1e6)
        step_us.append((t2 - t1) * 1e6)
        fz = out[2]
    fmu.terminate()
    fmu.freeInstance()
    return total_us, step_us, fz


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ticks", type=int, default=2000)
    ap.add_argument("--rounds", type=int, default=3)
    a = ap.parse_args()
    vti_bin = vti.find_vti()
    with tempfile.TemporaryDirectory(prefix="vti-fmu-bench-") as t:
        subprocess.run([str(vti_bin), "fmu", "--out", t], check=True, capture_output=True, timeout=120)
        path = str(Path(t) / "vti-wheel.fmu")
        md, unzipdir = read_model_description(path), extract(path)
        rows = {"direct": [], "fmu": [], "dostep": []}
        same = True
        for r in range(a.rounds):
            with vti.Daemon(CONFIG, vti_bin=vti_bin) as d:
                direct, fz_direct = direct_run(d.instance, a.ticks)
            # A fresh daemon: the FMU's client is another copy of the client library and must
            # not share the process with the package's live nodes (docs/FMU.md).
            with vti.Daemon(CONFIG, vti_bin=vti_bin) as d:
                total, step, fz_fmu = fmu_run(unzipdir, md, d.instance, a.ticks)
            same &= abs(fz_direct - fz_fmu) <= 1e-9 * max(abs(fz_direct), 1.0)
            rows["direct"].append(statistics.median(direct))
            rows["fmu"].append(statistics.median(total))
            rows["dostep"].append(statistics.median(step))
            print(f"round {r + 1}: direct p50 {rows['direct'][-1]:.0f} µs, FMU p50 {rows['fmu'][-1]:.0f} µs "
                  f"(doStep {rows['dostep'][-1]:.0f} µs); F_z {fz_direct:.3f} / {fz_fmu:.3f} N", flush=True)
    direct50, fmu50, step50 = (statistics.median(rows[k]) for k in ("direct", "fmu", "dostep"))
    print(f"{a.ticks} ticks x {a.rounds} rounds, one rigid lugged wheel, terrain 48 x 24 x 10, lock-step:")
    print(f"  direct client tick (vti package):        p50 {direct50:7.1f} µs")
    print(f"  FMU tick (set inputs, doStep, get):      p50 {fmu50:7.1f} µs   ({fmu50 / direct50:.2f}x, "
          f"{fmu50 - direct50:+.1f} µs a tick)")
    print(f"    of which fmi3DoStep:                   p50 {step50:7.1f} µs")
    print(f"  final F_z: {'the same' if same else 'DIFFERENT'} in both")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
