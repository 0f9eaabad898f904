"""The `vti` package against a real daemon: patches as arrays, the road query, the traction
model's closed form, the tires, errors as exceptions, and a Python-driven rigid tire that is
bitwise the Rust reference client (`vti run`) on the same scenario."""

import csv
import math
import subprocess

import numpy as np
import pytest

import vti
from conftest import daemon_config, vti_bin


def first_patch(c, w, tick, centre=(0.5, 0.0, 0.7)):
    c.send_state(w, tick, centre, 0.625, 0.3)
    return c.wait_patch(w, tick)


def test_patch_arrays_are_the_nodes_and_the_road_query_is_bilinear_in_them(daemon):
    with vti.Client(daemon.instance, "pytest", 20.0) as c:
        reg = c.register()
        assert reg.spacing_m == pytest.approx(0.0254)
        p = first_patch(c, reg.wheel_id, reg.start_tick)
        ny, nx = p.shape
        assert p.height_m.shape == (ny, nx) and p.normal.shape == (ny, nx, 3) and p.uscs.shape == (ny, nx)
        # The fresh terrain is flat at 0 with the CL preset everywhere.
        assert np.all(p.height_m == 0.0) and np.all(p.uscs == p.uscs[0, 0])
        assert np.allclose(p.normal[..., 2], 1.0) and np.all(p.stiffness_pa_m > 0)
        assert np.allclose(p.cohesion_pa, 12900.0)
        # Node (j, i) sits at origin + (i, j)·spacing: the query there gives the node's values.
        ox, oy = p.origin_m
        jj, ii = np.mgrid[0:ny, 0:nx]
        x, y = (ox + ii * p.spacing_m).ravel(), (oy + jj * p.spacing_m).ravel()
        r = p.road(x, y)
        assert r["inside"].all()
        assert np.allclose(r["stiffness_pa_m"], p.stiffness_pa_m.ravel().astype(np.float64), rtol=1e-6)
        # Halfway between two nodes the query is their mean; outside it is NaN.
        mid = p.road(np.array([ox + 0.5 * p.spacing_m]), np.array([oy]))
        k = p.stiffness_pa_m.astype(np.float64)
        assert mid["stiffness_pa_m"][0] == pytest.approx(0.5 * (k[0, 0] + k[0, 1]), rel=1e-6)
        out = p.road(np.array([ox - 1.0]), np.array([oy]))
        assert not out["inside"][0] and math.isnan(out["height_m"][0])


def test_traction_on_arrays_is_the_closed_form(daemon):
    with vti.Client(daemon.instance, "pytest", 20.0) as c:
        reg = c.register()
        p = first_patch(c, reg.wheel_id, reg.start_tick)
        ox, oy = p.origin_m
        n = 5
        pen = np.linspace(0.001, 0.02, n)
        pos = np.column_stack([np.full(n, ox + 2 * p.spacing_m), np.full(n, oy + 2 * p.spacing_m), -pen])
        vel = np.tile([0.1, 0.0, 0.0], (n, 1))
        area = np.full(n, 1e-3)
        memory = np.zeros(n)
        params = vti.TractionParams()
        out = vti.traction(params, p, pos, vel, area, memory, 0.05)
        k = float(p.stiffness_pa_m[2, 2])
        sigma_s = float(p.surface_stress_pa[2, 2])
        # p = σ_s + k·δ on flat ground (no vertical velocity), the soil pushed straight down.
        assert np.allclose(out["pressure_pa"], sigma_s + k * pen, rtol=1e-6)
        assert np.allclose(out["force_on_soil_n"][:, 2], -(sigma_s + k * pen) * area, rtol=1e-6)
        # The Janosi memory advanced by |slip|·dt in place; the shear drags the soil along +x.
        assert np.allclose(memory, 0.1 * 0.05)
        assert np.all(out["force_on_soil_n"][:, 0] > 0)
        # τ = τ_max (1 − e^(−j/K)) with the interlock blend, as PHYSICS.md §5 writes it.
        kappa = 1 - math.exp(-0.1 / params.interlock_velocity_m_s)
        phi, coh, kj = float(p.friction_angle_rad[2, 2]), float(p.cohesion_pa[2, 2]), float(p.shear_modulus_k_m[2, 2])
        sigma = out["pressure_pa"]
        tau_max = kappa * (coh + sigma * math.tan(phi)) + (1 - kappa) * params.rubber_friction * sigma
        assert np.allclose(out["shear_pa"], tau_max * (1 - math.exp(-0.005 / kj)), rtol=1e-6)
        # Bad shapes are ValueErrors naming the argument.
        with pytest.raises(ValueError, match="velocity_m_s"):
            vti.traction(params, p, pos, vel[:2], area, memory, 0.05)
        with pytest.raises(ValueError, match="dt_s"):
            vti.traction(params, p, pos, vel, area, memory, float("nan"))


def test_errors_carry_the_daemons_reason(daemon):
    with pytest.raises(vti.NoDaemon, match="no VTI daemon serves instance 'nobody-here'"):
        vti.Client("nobody-here", "pytest", 0.3)
    with vti.Client(daemon.instance, "pytest-a", 20.0) as a, vti.Client(daemon.instance, "pytest-b", 20.0) as b:
        w = a.register().wheel_id
        with pytest.raises(vti.Refused):
            b.register(w)
        tick = a.register(w + 1).start_tick
        a.release(w + 1)
        p = first_patch(a, w, tick)
        assert p.tick == tick
        with pytest.raises(vti.Rejected, match="non-finite"):
            a.send_contacts(w, tick, np.array([[0.5, 0.0, 0.0]]), np.array([[0.0, 0.0, np.nan]]), np.array([1e-3]))
            a.wait_energy(w, tick, 5.0)
        with pytest.raises(ValueError, match="force_n"):
            a.send_contacts(w, tick, np.zeros((2, 3)), np.zeros((3, 3)), np.zeros(2))
        with pytest.raises(ValueError, match="radius_m"):
            vti.RigidTire(radius_m=-1.0)
        with pytest.raises(ValueError, match="radial_stiffness_pa_m"):
            vti.FlexTire(radial_stiffness_pa_m=0.0)


SCENARIO = """
name = "pytest-parity"
dt_s = 0.05
sink_m = 0.05
sink_time_s = 0.5
speed_m_s = 0.67056
slip = 0.15
drive_time_s = 1.0
start_m = [0.7, 0.0]
""" + """
[terrain]
columns = [60, 24]
layers = 20
origin_m = [0.0, -0.3048]
influence_radius_m = 0.6
"""


def test_a_python_rigid_tire_is_bitwise_the_rust_reference_client(tmp_out):
    """`vti run` (the Rust client, terrain stepped in process) and this package driving the same
    prescribed motion against a daemon give the same spindle forces and energy, bit for bit."""
    scenario = tmp_out / "parity.toml"
    scenario.write_text(SCENARIO)
    subprocess.run([str(vti_bin()), "run", str(scenario), "--in-process", "--out", str(tmp_out / "rust")], check=True, timeout=300,
                   capture_output=True)
    with open(tmp_out / "rust" / "timeseries.csv") as f:
        rust = list(csv.DictReader(f))
    dt, r, sink_m, sink_ticks, speed, slip = 0.05, 0.6, 0.05, 10, 0.67056, 0.15
    tire, params = vti.RigidTire(), vti.TractionParams()
    z_top = 0.0 + tire.outer_radius_m
    omega_drive = speed / ((1.0 - slip) * r)
    rows = []
    with vti.Daemon(daemon_config(0.05), vti_bin=vti_bin()) as d, vti.Client(d.instance, "pytest-parity", 20.0) as c:
        w = c.register(0).wheel_id
        z, spin = z_top, 0.0
        for k in range(len(rust)):
            sinking = k < sink_ticks
            if sinking:
                x, vx, vz, omega = 0.7, 0.0, -sink_m / 0.5, 0.0
                z = z_top - sink_m * ((k + 1) / sink_ticks)
            else:
                x, vx, vz, omega = 0.7 + speed * dt * (k - sink_ticks + 1), speed, 0.0, omega_drive
            spin += omega * dt
            centre = (x, 0.0, z)
            c.send_state(w, k, centre, tire.outer_radius_m, tire.width_m,
                         orientation_wxyz=(math.cos(0.5 * spin), 0.0, math.sin(0.5 * spin), 0.0),
                         linear_velocity_m_s=(vx, 0.0, vz), angular_velocity_rad_s=(0.0, omega, 0.0), sim_time_s=k * dt)
            patch = c.wait_patch(w, k)
            f = tire.contact(params, patch, centre, (vx, 0.0, vz), spin, omega, dt)
            c.send_tire_contacts(w, k, f)
            e = c.wait_energy(w, k)
            rows.append((f.spindle_force_n, e.energy_total_j))
    assert len(rows) == 30
    for k, (row, (force, energy)) in enumerate(zip(rust, rows)):
        assert [float(row["fx_n"]), float(row["fy_n"]), float(row["fz_n"])] == list(force), f"tick {k}"
        assert float(row["energy_total_j"]) == energy, f"tick {k}"
    assert rows[-1][0][2] > 1000.0 and rows[-1][1] > 0.0, "the wheel carries load and the soil absorbed energy"


def test_a_client_on_another_machine_gets_the_same_patch_through_the_bridge(daemon):
    """`remote=` (or VTI_REMOTE) speaks Zenoh to a `vti bridge` beside the daemon: the same API,
    and the same patch a local client gets at the same place."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        ep = f"tcp/127.0.0.1:{s.getsockname()[1]}"
    bridge = subprocess.Popen(
        [str(vti_bin()), "bridge", "--instance", daemon.instance, "--listen", ep, "--report-every-s", "0"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        with vti.Client(daemon.instance, "pytest-far", 20.0, remote=ep) as far, vti.Client(
            daemon.instance, "pytest-near", 20.0
        ) as near:
            assert far.remote and not near.remote
            rf, rn = far.register(), near.register()
            assert rf.wheel_id != rn.wheel_id and rf.start_tick == rn.start_tick
            pf = first_patch(far, rf.wheel_id, rf.start_tick)
            pn = first_patch(near, rn.wheel_id, rn.start_tick)
            assert pf.shape == pn.shape and pf.origin_m == pn.origin_m
            for field in ("height_m", "normal", "stiffness_pa_m", "cohesion_pa", "uscs"):
                assert np.array_equal(getattr(pf, field), getattr(pn, field)), field
    finally:
        bridge.terminate()
        bridge.wait(timeout=20)
