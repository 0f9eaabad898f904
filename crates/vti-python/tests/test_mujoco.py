"""The MuJoCo vehicle of examples/mujoco/drive.py on VTI, with the real simulator: it settles on
its wheels with Σ F_z = m·g, each wheel sinks as far as a load-driven `vti run` wheel at the same
load, a 20 m drive leaves ruts under the wheels only, the vehicle loses speed faster on soft soil
than on firm, and two lock-step runs are bitwise equal."""

import csv
import json
import subprocess
import sys

import numpy as np

from conftest import ROOT, vti_bin

sys.path.insert(0, str(ROOT / "examples" / "mujoco"))
import drive  # noqa: E402

# 2 ms steps with the soil every 5 (100 Hz): the example's 1 kHz default, at half the cost.
FAST = ["--dt-s", "0.002", "--soil-every", "5", "--quiet", "--vti", str(vti_bin())]


def run(out, *args):
    assert drive.main([*FAST, "--out", str(out), *args]) == 0
    return json.loads((out / "summary.json").read_text())


def test_settles_with_its_weight_on_the_wheels(tmp_out):
    s = run(tmp_out / "settle", "--settle-s", "1.5", "--distance-m", "0", "--no-pictures")
    assert abs(s["settled_sum_fz_n"] - s["weight_n"]) < 0.02 * s["weight_n"], s
    assert all(0.01 < v < 0.1 for v in s["settled_sinkage_m"].values()), s


def test_each_wheel_sinks_like_a_single_load_driven_wheel(tmp_out):
    s = run(tmp_out / "settle", "--settle-s", "1.5", "--distance-m", "0", "--no-pictures")
    load = s["settled_sum_fz_n"] / 4
    # The same tire, soil and soil time step, one wheel carrying `load` in `vti run`.
    v, t = drive.Vehicle(), drive.Terrain(x0_m=-2.5, length_m=6.0, half_width_m=1.5, spacing_m=0.05, layers=12,
                                          layer_m=0.05, soil="soft")
    scenario = tmp_out / "single.toml"
    scenario.write_text(f"""
name = "single"
dt_s = 0.01
mode = "load"
load_n = {load}
sink_time_s = 1.5
drive_time_s = 0.0
speed_m_s = 0.0
start_m = [1.0, 0.7]

[tire]
radius_m = {v.wheel_radius_m}
width_m = {v.wheel_width_m}
lugs = 0
lug_height_m = 0.0
point_spacing_m = 0.025
""" + t.toml())
    subprocess.run([str(vti_bin()), "run", str(scenario), "--in-process", "--out", str(tmp_out / "single")],
                   check=True, timeout=600, capture_output=True)
    with open(tmp_out / "single" / "timeseries.csv") as f:
        single = float(list(csv.DictReader(f))[-1]["sinkage_m"])
    assert single > 0.01, "the soft soil takes a visible rut"
    for wheel, sinkage in s["settled_sinkage_m"].items():
        assert abs(sinkage - single) < 0.10 * single, f"{wheel}: {sinkage} m vs the single wheel's {single} m"


def test_on_soft_flexible_tires_it_carries_its_weight_with_shallower_ruts(tmp_out):
    rigid = run(tmp_out / "rigid", "--settle-s", "1.5", "--distance-m", "0", "--no-pictures")
    flex = run(tmp_out / "flex", "--settle-s", "1.5", "--distance-m", "0", "--no-pictures", "--tire", "flex",
               "--flex-stiffness", "3e5")
    assert abs(flex["settled_sum_fz_n"] - flex["weight_n"]) < 0.02 * flex["weight_n"], flex
    for w in drive.WHEELS:
        assert flex["settled_rut_m"][w] < 0.9 * rigid["settled_rut_m"][w], (w, flex["settled_rut_m"], rigid["settled_rut_m"])


def test_a_20_m_drive_leaves_ruts_under_the_wheels_only(tmp_out):
    s = run(tmp_out / "drive", "--distance-m", "20", "--settle-s", "0.5")
    assert s["distance_m"] >= 20.0
    for name in ["motion.csv", "terrain.vtk", "vehicle.png", "rut.png"]:
        assert (tmp_out / "drive" / name).stat().st_size > 1000, name
    h = np.load(tmp_out / "drive" / "surface.npy")
    t = s["terrain"]
    ys = t["origin_m"][1] + (np.arange(h.shape[0]) + 0.5) * t["spacing_m"]
    xs = t["origin_m"][0] + (np.arange(h.shape[1]) + 0.5) * t["spacing_m"]
    stretch = (xs > 2.0) & (xs < 18.0)  # driven over by every wheel, away from where it stood
    sink = -h[:, stretch]
    near_track = np.min([np.abs(ys - y) for y in s["track_y_m"]], axis=0) < 0.25
    on_track = np.min([np.abs(ys - y) for y in s["track_y_m"]], axis=0) < 0.05
    assert sink[on_track].min() > 0.005, "a rut all along each track"
    assert np.abs(sink[~near_track]).max() < 0.1 * sink[on_track].mean(), "no rut off the tracks"
    with open(tmp_out / "drive" / "motion.csv") as f:
        rows = list(csv.DictReader(f))
    assert float(rows[-1]["x_m"]) > 19.0 and all(np.isfinite(float(v)) for v in rows[-1].values())


def test_it_loses_speed_faster_on_soft_soil_than_on_firm(tmp_out):
    coast = ["--torque-nm", "0", "--speed-m-s", "3", "--distance-m", "4", "--settle-s", "0.5", "--no-pictures"]
    soft, firm = run(tmp_out / "soft", *coast, "--soil", "soft"), run(tmp_out / "firm", *coast, "--soil", "firm")
    loss = lambda s: (s["start_speed_m_s"] - s["final_speed_m_s"]) / max(s["distance_m"], 1e-9)
    assert loss(soft) > 1.5 * loss(firm) > 0, (soft, firm)
    assert soft["energy_total_j"] > firm["energy_total_j"]


def test_two_lock_step_runs_are_bitwise_equal(tmp_out):
    args = ["--distance-m", "0.5", "--settle-s", "0.2", "--no-pictures", "--csv-every", "1"]
    a, b = run(tmp_out / "a", *args), run(tmp_out / "b", *args)
    assert (tmp_out / "a" / "motion.csv").read_bytes() == (tmp_out / "b" / "motion.csv").read_bytes()
    assert a["energy_total_j"] == b["energy_total_j"] > 0
