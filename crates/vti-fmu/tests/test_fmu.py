"""The wheel FMUs under fmpy (the FMI reference importer in Python), against a daemon each test
starts and stops: both FMUs validate; the paper's low-slip motion fed as an input table gives the
spindle forces and energy of `vti run --in-process` on the same scenario; four instances in one
master are four wheels; errors reach the importer's log; terminating releases the wheel."""

import csv
import math
import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu

import vti

ROOT = Path(__file__).resolve().parents[3]
DT = 0.05
# 2.5 m long: the soil one outer radius ahead of the wheel is still undisturbed at the end.
TERRAIN = """
[terrain]
columns = [100, 24]
layers = 20
origin_m = [0.0, -0.3048]
influence_radius_m = 0.6
"""
SCENARIO = f"""
name = "fmu-parity"
dt_s = {DT}
sink_m = 0.05
sink_time_s = 0.5
speed_m_s = 0.67056
slip = 0.15
drive_time_s = 1.0
start_m = [0.7, 0.0]
{TERRAIN}"""


def vti_bin() -> Path:
    return vti.find_vti(os.environ.get("VTI_BIN") or ROOT / "target" / "debug" / "vti")


def daemon_config(terrain: str = TERRAIN, min_wheels: int = 1) -> str:
    return (f"dt_s = {DT}\nlock_step_min_wheels = {min_wheels}\ncheckpoint_every_s = 0.0\nbackend = \"cpu\"\n"
            f"stats_period_s = 1000.0\nlock_step_timeout_s = 30.0\n{terrain}")


@pytest.fixture(scope="module")
def fmus():
    with tempfile.TemporaryDirectory(prefix="vti-fmu-") as t:
        subprocess.run([str(vti_bin()), "fmu", "--out", t], check=True, timeout=120, capture_output=True)
        yield {3: Path(t) / "vti-wheel.fmu", 2: Path(t) / "vti-wheel-fmi2.fmu"}


@pytest.fixture
def tmp_out():
    with tempfile.TemporaryDirectory(prefix="vti-fmu-test-") as t:
        yield Path(t)


def paper_motion(ticks: int, y: float = 0.0):
    """The inputs of `vti run`'s prescribed motion at each tick (as crates/vti-cli/src/run.rs
    computes them): sink 5 cm in 0.5 s, then 0.67056 m/s at 15 % slip."""
    r, r_out, sink_m, sink_ticks, speed, slip = 0.6, 0.625, 0.05, 10, 0.67056, 0.15
    omega_drive = speed / ((1.0 - slip) * r)
    rows, spin, z = [], 0.0, r_out
    for k in range(ticks):
        if k < sink_ticks:
            x, vx, vz, omega = 0.7, 0.0, -sink_m / 0.5, 0.0
            z = r_out - sink_m * ((k + 1) / sink_ticks)
        else:
            x, vx, vz, omega = 0.7 + speed * DT * (k - sink_ticks + 1), speed, 0.0, omega_drive
        spin += omega * DT
        rows.append((k * DT, x, y, z, math.cos(0.5 * spin), 0.0, math.sin(0.5 * spin), 0.0, vx, 0.0, vz, 0.0, omega, 0.0))
    return rows


INPUTS = ["pos_x", "pos_y", "pos_z", "q_w", "q_x", "q_y", "q_z", "v_x", "v_y", "v_z", "omega_x", "omega_y", "omega_z"]
OUTPUTS = ["F_x", "F_y", "F_z", "M_y", "energy", "energy_total", "sinkage", "slip", "patch_length", "contact_points", "wheel"]


def test_both_fmus_validate(fmus):
    for version, path in fmus.items():
        assert validate_fmu(str(path)) == [], f"FMI {version}"
        md = read_model_description(str(path))
        assert md.fmiVersion == f"{version}.0"
        assert md.coSimulation.modelIdentifier == "vti_wheel"
        assert md.coSimulation.canGetAndSetFMUstate is False
        assert [v.name for v in md.modelVariables if v.causality == "input"] == INPUTS


@pytest.mark.parametrize("version", [3, 2])
def test_an_input_table_of_the_papers_motion_gives_the_in_process_forces(fmus, tmp_out, version):
    scenario = tmp_out / "parity.toml"
    scenario.write_text(SCENARIO)
    subprocess.run([str(vti_bin()), "run", str(scenario), "--in-process", "--out", str(tmp_out / "rust")], check=True,
                   timeout=300, capture_output=True)
    with open(tmp_out / "rust" / "timeseries.csv") as f:
        rust = list(csv.DictReader(f))
    assert len(rust) == 30
    table = np.array(paper_motion(len(rust)), dtype=[("time", np.float64)] + [(n, np.float64) for n in INPUTS])
    with vti.Daemon(daemon_config(), vti_bin=vti_bin()) as d:
        result = simulate_fmu(str(fmus[version]), fmi_type="CoSimulation", start_values={"instance": d.instance},
                              input=table, output=OUTPUTS, step_size=DT, output_interval=DT, stop_time=len(rust) * DT,
                              timeout=120)
    assert len(result) == len(rust) + 1, "one sample at the start, one after each step"
    worst = 0.0
    for k, row in enumerate(rust):
        out = result[k + 1]
        assert out["wheel"] == 0
        for name, col in [("F_x", "fx_n"), ("F_y", "fy_n"), ("F_z", "fz_n"), ("M_y", "my_nm")]:
            want = float(row[col])
            # Not bitwise: the FMU takes the spin back out of the orientation quaternion, and
            # fmpy's step sizes are differences of communication points (rounding, 1e-16).
            assert out[name] == pytest.approx(want, rel=1e-12, abs=1e-9), f"FMI {version} tick {k} {name}"
            worst = max(worst, abs(out[name] - want) / max(abs(want), 1.0))
        # Lock-step energy is reported one step later (the soil steps once every wheel sent
        # its contacts, after this wheel's doStep returned).
        if k >= 1:
            assert out["energy"] == pytest.approx(float(rust[k - 1]["energy_step_j"]), rel=1e-12, abs=1e-12), f"tick {k}"
            assert out["energy_total"] == pytest.approx(float(rust[k - 1]["energy_total_j"]), rel=1e-12, abs=1e-12), f"tick {k}"
        # Sinkage from the highest surface ahead: the surface only settles, so never more than
        # the depth below the undisturbed ground (`vti run`'s), and less by at most the
        # settlement the subsoil spreads ahead of the tire.
        assert float(row["sinkage_m"]) - 5e-3 <= out["sinkage"] <= float(row["sinkage_m"]) + 1e-9, f"tick {k}"
        assert out["slip"] == pytest.approx(float(row["slip"]), abs=1e-9), f"tick {k}"
        assert out["contact_points"] == int(row["contacts"])
    last = result[-1]
    assert last["F_z"] > 1000.0 and last["patch_length"] > 0.1, "the wheel carries load on a patch"
    print(f"FMI {version}: worst relative force difference to vti run --in-process: {worst:.2e}")


_EXTRACTED: dict = {}


@pytest.fixture(scope="module", autouse=True)
def _remove_extracted_fmus():
    """The extracted FMUs (a debug build: over 200 MB each) go when the module's tests are done."""
    yield
    for unzipdir in _EXTRACTED.values():
        shutil.rmtree(unzipdir, ignore_errors=True)
    _EXTRACTED.clear()


def instantiate(path: Path, name: str, log: list):
    """An FMI 3.0 instance of the FMU, logging into `log`. The FMU is extracted once, so every
    instance runs the same loaded binary, as FMI importers do (see crates/vti-fmu/README.md on
    loading two copies into one process)."""
    md = read_model_description(str(path))
    if path not in _EXTRACTED:
        # (setdefault would extract again on every call, leaving a copy in /tmp each time.)
        _EXTRACTED[path] = extract(str(path))
    unzipdir = _EXTRACTED[path]
    fmu = FMU3Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier="vti_wheel", instanceName=name)
    fmu.instantiate(loggingOn=True, logMessage=lambda env, status, category, message: log.append((status, message.decode())))
    return fmu, {v.name: v.valueReference for v in md.modelVariables}


def test_four_instances_in_one_master_are_four_wheels(fmus):
    terrain = TERRAIN.replace("columns = [100, 24]", "columns = [100, 400]")
    spacing_y = 0.0254 * 80  # whole columns apart, far beyond each other's influence radius
    ticks = 16
    log: list = []
    with vti.Daemon(daemon_config(terrain, min_wheels=4), vti_bin=vti_bin()) as d:
        wheels = [instantiate(fmus[3], f"wheel{i}", log) for i in range(4)]
        for fmu, vr in wheels:
            fmu.setString([vr["instance"]], [d.instance])
            fmu.enterInitializationMode(startTime=0.0)
        for fmu, _ in wheels:
            fmu.exitInitializationMode()
        ids = [int(fmu.getInt32([vr["wheel"]])[0]) for fmu, vr in wheels]
        assert sorted(ids) == [0, 1, 2, 3], ids
        motions = [paper_motion(ticks, y=(i + 1) * spacing_y) for i in range(4)]
        forces = [[] for _ in wheels]
        for k in range(ticks):
            for i, (fmu, vr) in enumerate(wheels):
                fmu.setFloat64([vr[n] for n in INPUTS], list(motions[i][k][1:]))
                try:
                    fmu.doStep(currentCommunicationPoint=k * DT, communicationStepSize=DT)
                except Exception as e:
                    raise AssertionError(f"wheel {i} tick {k}: {log}") from e
                forces[i].append(fmu.getFloat64([vr["F_x"], vr["F_z"], vr["energy"]]))
        for fmu, _ in wheels:
            fmu.terminate()
            fmu.freeInstance()
    # The same motion on the same soil, whole columns and 2 m apart (no wheel within reach of
    # another's stress): the same forces on every wheel, to rounding. (At 0.76 m the wheels'
    # stress regions meet, and the outer wheels differ from the inner ones by 1e-4.)
    for i in range(1, 4):
        for k in range(ticks):
            assert forces[i][k] == pytest.approx(forces[0][k], rel=1e-9, abs=1e-9), f"wheel {i} tick {k}"
    for i in range(4):
        assert forces[i][-1][1] > 1000.0 and forces[i][-1][2] > 0.0, f"wheel {i}: load carried, energy absorbed"
    assert not [m for s, m in log if s >= 3], log


def test_errors_reach_the_importers_log_and_terminate_releases_the_wheel(fmus):
    log: list = []
    fmu, vr = instantiate(fmus[3], "lonely", log)
    fmu.setString([vr["instance"]], ["vti-fmu-test-nobody"])
    fmu.setFloat64([vr["connect_timeout"]], [0.5])
    fmu.enterInitializationMode(startTime=0.0)
    with pytest.raises(Exception, match="status 3"):
        fmu.exitInitializationMode()
    assert any("no VTI daemon serves instance 'vti-fmu-test-nobody'" in m for s, m in log if s == 3), log
    fmu.freeInstance()
    with vti.Daemon(daemon_config(), vti_bin=vti_bin()) as d:
        log.clear()
        a, vr = instantiate(fmus[3], "a", log)
        with pytest.raises(Exception, match="status 3"):
            a.setFloat64([vr["pos_x"]], [float("nan")])
        assert any("pos_x = NaN: must be finite" in m for _, m in log), log
        a.setString([vr["instance"]], [d.instance])
        a.setInt32([vr["wheel_id"]], [0])
        a.enterInitializationMode(startTime=0.0)
        a.exitInitializationMode()
        with pytest.raises(Exception, match="status 3"):
            a.setFloat64([vr["radius"]], [0.3])
        assert any("`radius` cannot be set after initialization" in m for _, m in log), log
        # A second wheel asking for the same id is refused, with the daemon's reason.
        b, _ = instantiate(fmus[3], "b", log)
        b.setString([vr["instance"]], [d.instance])
        b.setInt32([vr["wheel_id"]], [0])
        b.enterInitializationMode(startTime=0.0)
        log.clear()
        with pytest.raises(Exception, match="status 3"):
            b.exitInitializationMode()
        assert any("refused" in m and "wheel" in m for s, m in log if s == 3), log
        b.freeInstance()
        a.terminate()
        a.freeInstance()
        # Terminate released wheel 0: a new instance gets it.
        c, _ = instantiate(fmus[3], "c", log)
        c.setString([vr["instance"]], [d.instance])
        c.setInt32([vr["wheel_id"]], [0])
        c.enterInitializationMode(startTime=0.0)
        c.exitInitializationMode()
        assert c.getInt32([vr["wheel"]])[0] == 0
        c.terminate()
        c.freeInstance()


def test_in_real_time_a_step_does_not_wait_for_the_soil_and_reports_its_energy(fmus):
    """`real_time = true` against a real-time daemon: each doStep is answered from the latest
    surface; the energies of the soil steps are reported once each, on the step that saw them."""
    config = daemon_config().replace("dt_s = 0.05", "mode = \"real_time\"\ntick_rate_hz = 200.0\nsoil_rate_hz = 50.0")
    log: list = []
    with vti.Daemon(config, vti_bin=vti_bin()) as d:
        fmu, vr = instantiate(fmus[3], "rt", log)
        fmu.setString([vr["instance"]], [d.instance])
        fmu.setBoolean([vr["real_time"]], [True])
        fmu.enterInitializationMode(startTime=0.0)
        fmu.exitInitializationMode()
        ins = [vr[n] for n in INPUTS]
        soil_steps, energies, fz = [], [], 0.0
        for k in range(100):
            fmu.setFloat64(ins, [0.7, 0.0, 0.625 - 0.03, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
            fmu.doStep(currentCommunicationPoint=k * 0.005, communicationStepSize=0.005)
            fz, energy, total = fmu.getFloat64([vr["F_z"], vr["energy"], vr["energy_total"]])
            energies.append(energy)
            soil_steps.append(fmu.getInt32([vr["soil_step"]])[0])
            time.sleep(0.005)
        fmu.terminate()
        fmu.freeInstance()
    # The soil sinks under the held wheel with every soil step, and how many come in the run
    # follows the wall clock (a loaded machine: more): only that it still carries load.
    assert fz > 100.0, "the pressed wheel carries load"
    assert soil_steps == sorted(soil_steps) and soil_steps[-1] - soil_steps[0] >= 5, soil_steps
    # Each soil step's energy once: with one wheel, the reported steps add up to the daemon's
    # running total. (Not all positive: the pressed soil springs back as it settles away.)
    assert sum(e != 0.0 for e in energies) >= 5, energies
    assert math.fsum(energies) == pytest.approx(total, rel=1e-9, abs=1e-9), (energies, total)
    assert not [m for s, m in log if s >= 3], log
