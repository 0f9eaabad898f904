#!/usr/bin/env python3
"""A four-wheel vehicle in MuJoCo driving on VTI's deformable soil, in lock-step.

MuJoCo integrates the chassis (free joint), four sprung struts (slide joints with springs and
dampers) and four driven wheels (hinges); its own wheel-ground contact is off. Every MuJoCo step
each wheel's pose goes to VTI, VTI answers with the wheel's patch of the current soil surface, the
tire model (vti.RigidTire or vti.FlexTire: pressure from the patch, Janosi-Hanamoto shear,
bulldozing) gives the force and moment the soil puts on the wheel, MuJoCo applies them to the
wheel body, and the contact points go back to VTI, which compacts the soil under them.

    python examples/mujoco/drive.py                    # 20 m on soft clay, daemon started here
    python examples/mujoco/drive.py --soil SP --tire flex --out out/mujoco-sand

Writes, in --out: motion.csv (the vehicle's motion and each wheel's forces, per step),
terrain.vtk (the final surface), vehicle.png (the vehicle rendered on the deformed terrain,
MuJoCo's height field updated from VTI's patches), rut.png (the rut: map and cross-section),
summary.json. Exits non-zero with a message when the daemon fails or a wheel leaves the terrain.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")
import mujoco  # noqa: E402

import vti  # noqa: E402

WHEELS = ("fl", "fr", "rl", "rr")

# Named soils from field measurements (texture, water content, bulk density; the precompression
# stress by Saffih-Hdadi et al. 2009), or any USCS preset by its symbol (CL, CH, SP, ...).
SOILS = {
    "soft": '{ uscs = "CH", clay_pct = 45.0, sand_pct = 15.0, water_content_pct = 20.0, bulk_density_kg_m3 = 1150.0 }',
    "firm": '{ uscs = "SM", clay_pct = 10.0, sand_pct = 70.0, water_content_pct = 10.0, bulk_density_kg_m3 = 1600.0 }',
}


@dataclass
class Vehicle:
    """The vehicle's dimensions and masses (a light utility vehicle)."""

    chassis_mass_kg: float = 1200.0
    chassis_half_m: tuple = (1.2, 0.6, 0.15)
    wheelbase_m: float = 2.0
    track_m: float = 1.4
    strut_mass_kg: float = 15.0
    wheel_mass_kg: float = 25.0
    wheel_radius_m: float = 0.35
    wheel_width_m: float = 0.25
    spring_n_m: float = 60000.0
    damper_n_s_m: float = 5000.0
    ride_height_m: float = 0.1  # strut travel below the chassis at rest length

    @property
    def mass_kg(self) -> float:
        return self.chassis_mass_kg + 4 * (self.strut_mass_kg + self.wheel_mass_kg)

    def corners(self):
        a, b = 0.5 * self.wheelbase_m, 0.5 * self.track_m
        return {"fl": (a, b), "fr": (a, -b), "rl": (-a, b), "rr": (-a, -b)}


@dataclass
class Terrain:
    """The soil block the vehicle drives on (x along the drive)."""

    x0_m: float
    length_m: float
    half_width_m: float
    spacing_m: float
    layers: int
    layer_m: float
    soil: str

    @property
    def columns(self):
        return (round(self.length_m / self.spacing_m), round(2 * self.half_width_m / self.spacing_m))

    @property
    def origin(self):
        return (self.x0_m, -self.half_width_m)

    def toml(self) -> str:
        nx, ny = self.columns
        return f"""
[terrain]
origin_m = [{self.origin[0]}, {self.origin[1]}]
columns = [{nx}, {ny}]
spacing_m = {self.spacing_m}
layers = {self.layers}
layer_thickness_m = {self.layer_m}
influence_radius_m = 0.6

[terrain.soil_map]
default = "ground"

[[terrain.soil_map.profiles.ground]]
soil = {SOILS.get(self.soil, '{ preset = "%s" }' % self.soil)}
"""


def mjcf(v: Vehicle, t: Terrain, start_x: float, drop_m: float, hfield_depth_m: float) -> str:
    """The vehicle and a visual-only height field of the terrain (every geom: no contact)."""
    nx, ny = t.columns
    cx = t.x0_m + 0.5 * t.length_m
    hx, hy, hz = v.chassis_half_m
    r, w = v.wheel_radius_m, v.wheel_width_m
    z0 = r + v.ride_height_m + hz + drop_m
    struts = []
    for name, (x, y) in v.corners().items():
        struts.append(f"""
      <body name="strut_{name}" pos="{x} {y} {-hz - v.ride_height_m}">
        <joint name="susp_{name}" type="slide" axis="0 0 1" stiffness="{v.spring_n_m}" damping="{v.damper_n_s_m}"
               springref="{-v.chassis_mass_kg * 9.81 / 4 / v.spring_n_m:.6f}" range="-0.2 0.2" limited="true"/>
        <geom type="box" size="0.04 0.04 0.08" pos="0 0 0.08" mass="{v.strut_mass_kg}" rgba=".3 .3 .3 1"/>
        <body name="wheel_{name}">
          <joint name="spin_{name}" type="hinge" axis="0 1 0" damping="0.5"/>
          <geom type="cylinder" size="{r} {0.5 * w}" euler="90 0 0" mass="{v.wheel_mass_kg}" rgba=".12 .12 .12 1"/>
          <geom type="box" size="{0.8 * r} 0.01 0.04" pos="0 {0.5 * w + 0.01 if y > 0 else -0.5 * w - 0.01} 0"
                mass="0.001" rgba=".8 .8 .2 1"/>
        </body>
      </body>""")
    motors = "\n".join(f'    <motor name="drive_{n}" joint="spin_{n}" gear="1"/>' for n in WHEELS)
    return f"""
<mujoco model="vti-vehicle">
  <compiler angle="degree"/>
  <option timestep="0.001" gravity="0 0 -9.81" integrator="implicitfast"/>
  <visual><global offwidth="1280" offheight="720"/><quality shadowsize="4096"/></visual>
  <default><geom contype="0" conaffinity="0"/></default>
  <asset>
    <hfield name="terrain" nrow="{ny}" ncol="{nx}" size="{0.5 * t.length_m} {t.half_width_m} {hfield_depth_m} 0.05"/>
    <texture name="sky" type="skybox" builtin="gradient" rgb1=".5 .65 .85" rgb2=".9 .9 .95" width="64" height="64"/>
    <material name="soil" rgba=".55 .42 .28 1" specular="0.05"/>
  </asset>
  <worldbody>
    <light pos="{cx} 0 20" dir="0 0.3 -1" diffuse=".8 .8 .8" castshadow="true"/>
    <light pos="{cx} -10 10" dir="0 1 -1" diffuse=".3 .3 .3"/>
    <geom name="terrain" type="hfield" hfield="terrain" pos="{cx} 0 {-hfield_depth_m}" material="soil"/>
    <body name="chassis" pos="{start_x} 0 {z0}">
      <freejoint name="chassis"/>
      <geom type="box" size="{hx} {hy} {hz}" mass="{v.chassis_mass_kg}" rgba=".15 .35 .65 1"/>
      <geom type="box" size="{0.4 * hx} {0.9 * hy} {0.8 * hz}" pos="{-0.2 * hx} 0 {1.8 * hz}" mass="0.001" rgba=".2 .25 .3 1"/>
      <camera name="chase" pos="-5.5 -4.5 3.0" xyaxes="0.63 -0.77 0 0.33 0.27 0.9" mode="track"/>
      {"".join(struts)}
    </body>
  </worldbody>
  <actuator>
{motors}
  </actuator>
</mujoco>
"""


class Surface:
    """The soil surface as the wheels' patches have shown it: a (ny, nx) height grid on the
    terrain's columns, each patch written into it where it lies."""

    def __init__(self, t: Terrain):
        nx, ny = t.columns
        self.t = t
        self.h = np.zeros((ny, nx))

    def take(self, p: vti.Patch) -> np.ndarray:
        """Writes the patch's heights in; returns them ((ny, nx), world m)."""
        h = p.height_m
        ox, oy = p.origin_m
        s = self.t.spacing_m
        # Patch nodes sit on column centres: node (j, i) is column (j0 + j, i0 + i).
        i0 = round((ox - self.t.origin[0]) / s - 0.5)
        j0 = round((oy - self.t.origin[1]) / s - 0.5)
        ny, nx = p.shape
        a0, b0 = max(i0, 0), max(j0, 0)
        a1, b1 = min(i0 + nx, self.h.shape[1]), min(j0 + ny, self.h.shape[0])
        if a1 > a0 and b1 > b0:
            self.h[b0:b1, a0:a1] = h[b0 - j0:b1 - j0, a0 - i0:a1 - i0]
        return h


def survey(client, wheel_ids, t: Terrain, surface: Surface, tick: int) -> None:
    """The whole surface for the pictures: after the drive, the wheels ask for patches as
    large as the protocol allows (3 m x 3 m at 5 cm), side by side along the terrain, touching
    nothing. The patches during the drive cover only the wheel and a margin; the basin a wheel
    presses reaches farther."""
    half_y = t.half_width_m - t.spacing_m
    half_x = min(1.5, 4000 / (2 * half_y / t.spacing_m + 1) * t.spacing_m / 2 - t.spacing_m)
    xs = list(np.arange(t.x0_m + half_x, t.x0_m + t.length_m + half_x, 2 * half_x - t.spacing_m))
    ids = list(wheel_ids.values())
    empty = np.zeros((0, 3))
    while xs:
        batch, xs = xs[: len(ids)], xs[len(ids):]
        for i, w in enumerate(ids):
            x = batch[min(i, len(batch) - 1)]
            client.send_state(w, tick, (x, 0.0, 2.0), half_x - 0.1, 2 * (half_y - 0.1))
        for w in ids:
            surface.take(client.wait_patch(w, tick))
        for w in ids:
            client.send_contacts(w, tick, empty, empty, np.zeros(0))
        for w in ids:
            client.wait_energy(w, tick)
        tick += 1


def yaw_of(q) -> float:
    w, x, y, z = q
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def quat_mul(a, b):
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)


def write_vtk(path: Path, t: Terrain, h: np.ndarray) -> None:
    """The surface as a VTK structured grid (legacy ASCII), with the sinkage as point data."""
    ny, nx = h.shape
    s = t.spacing_m
    xs = t.origin[0] + (np.arange(nx) + 0.5) * s
    ys = t.origin[1] + (np.arange(ny) + 0.5) * s
    X, Y = np.meshgrid(xs, ys)
    pts = np.column_stack([X.ravel(), Y.ravel(), h.ravel()])
    with open(path, "w") as f:
        f.write("# vtk DataFile Version 3.0\nVTI terrain surface after the MuJoCo drive\nASCII\nDATASET STRUCTURED_GRID\n")
        f.write(f"DIMENSIONS {nx} {ny} 1\nPOINTS {nx * ny} double\n")
        np.savetxt(f, pts, fmt="%.6f")
        f.write(f"POINT_DATA {nx * ny}\nSCALARS sinkage_m double 1\nLOOKUP_TABLE default\n")
        np.savetxt(f, np.maximum(-h.ravel(), 0.0), fmt="%.6f")


def plot_rut(path: Path, t: Terrain, h: np.ndarray, track_y, x_section: float, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ny, nx = h.shape
    s = t.spacing_m
    ext = [t.origin[0], t.origin[0] + nx * s, t.origin[1], t.origin[1] + ny * s]
    fig, (a, b) = plt.subplots(2, 1, figsize=(11, 6.5), gridspec_kw={"height_ratios": [1.2, 1]})
    im = a.imshow(-h * 1e3, origin="lower", extent=ext, aspect="auto", cmap="magma_r", vmin=0)
    fig.colorbar(im, ax=a, label="sinkage, mm")
    a.axvline(x_section, color="c", lw=1, ls="--")
    a.set_xlabel("x, m")
    a.set_ylabel("y, m")
    a.set_title(title)
    j = min(max(int((x_section - t.origin[0]) / s), 0), nx - 1)
    ys = t.origin[1] + (np.arange(ny) + 0.5) * s
    b.plot(ys, h[:, j] * 1e3, "k-", lw=1.5)
    for y in track_y:
        b.axvline(y, color="grey", lw=0.8, ls=":")
    b.set_xlabel("y, m (cross-section at x = %.1f m; dotted: wheel centre lines)" % x_section)
    b.set_ylabel("surface height, mm")
    b.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def render(path: Path, model, data, t: Terrain, h: np.ndarray, depth: float) -> None:
    """MuJoCo's offscreen renderer: the vehicle on the height field VTI's patches gave."""
    ny, nx = h.shape
    model.hfield_data[:] = np.clip((h.ravel() + depth) / depth, 0.0, 1.0).astype(np.float32)
    mujoco.mj_forward(model, data)
    r = mujoco.Renderer(model, 720, 1280)
    try:
        r.update_scene(data, camera="chase")
        img = r.render()
    finally:
        r.close()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.imsave(path, img)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--soil", default="soft", help="soft (wet loose clay), firm (dry dense silty sand), or a USCS preset (CL, CH, SP, ...)")
    ap.add_argument("--tire", choices=["rigid", "flex"], default="rigid")
    ap.add_argument("--flex-stiffness", type=float, default=2e6, help="flexible tire's radial bed stiffness, Pa/m")
    ap.add_argument("--distance-m", type=float, default=20.0, help="stop after the chassis has moved this far")
    ap.add_argument("--max-seconds", type=float, default=30.0, help="simulated-time limit")
    ap.add_argument("--speed-m-s", type=float, default=2.0, help="target speed of the drive controller (and the start speed)")
    ap.add_argument("--torque-nm", type=float, default=400.0, help="drive torque limit per wheel (0: coast from the start speed)")
    ap.add_argument("--settle-s", type=float, default=1.5, help="stand still this long before driving (the last 0.2 s give the settled figures)")
    ap.add_argument("--drop-m", type=float, default=0.0, help="start with the wheels this far above the soil")
    ap.add_argument("--lower-s", type=float, default=0.8,
                    help="lower the vehicle onto the soil over this long (a jack under each wheel, its force ramped "
                         "from the vehicle's weight to zero; 0: drop it)")
    ap.add_argument("--dt-s", type=float, default=0.001, help="MuJoCo step = VTI lock-step tick, s")
    ap.add_argument("--soil-every", type=int, default=10, help="one soil step every this many ticks")
    ap.add_argument("--spacing-m", type=float, default=0.05, help="terrain grid spacing, m")
    ap.add_argument("--instance", default=None, help="use this running daemon (its config must fit) instead of starting one")
    ap.add_argument("--vti", default=None, help="the vti binary (default: $VTI_BIN, PATH, target/release, target/debug)")
    ap.add_argument("--out", default="out/mujoco", help="output directory")
    ap.add_argument("--csv-every", type=int, default=10, help="a CSV row every this many steps")
    ap.add_argument("--no-pictures", action="store_true", help="skip vehicle.png, rut.png and terrain.vtk")
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    if not (0 < a.dt_s <= 0.01):
        ap.error(f"--dt-s {a.dt_s}: must be in (0, 0.01] s (the wheels' contact needs small steps)")
    if a.soil_every < 1:
        ap.error("--soil-every must be ≥ 1")

    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    v = Vehicle()
    start_x = 0.0
    t = Terrain(x0_m=start_x - 2.5, length_m=a.distance_m + 6.0, half_width_m=1.5, spacing_m=a.spacing_m,
                layers=12, layer_m=0.05, soil=a.soil)
    depth = 0.3
    model = mujoco.MjModel.from_xml_string(mjcf(v, t, start_x, a.drop_m, depth))
    model.opt.timestep = a.dt_s
    data = mujoco.MjData(model)
    ids = {n: model.body(f"wheel_{n}").id for n in WHEELS}
    spin_q = {n: model.jnt_qposadr[model.joint(f"spin_{n}").id] for n in WHEELS}
    spin_v = {n: model.jnt_dofadr[model.joint(f"spin_{n}").id] for n in WHEELS}
    act = {n: model.actuator(f"drive_{n}").id for n in WHEELS}
    chassis = model.body("chassis").id
    mujoco.mj_forward(model, data)

    if a.tire == "rigid":
        tires = {n: vti.RigidTire(radius_m=v.wheel_radius_m, width_m=v.wheel_width_m, lugs=0, lug_height_m=0.0,
                                  point_spacing_m=0.5 * a.spacing_m) for n in WHEELS}
    else:
        tires = {n: vti.FlexTire(radius_m=v.wheel_radius_m, width_m=v.wheel_width_m, radial_stiffness_pa_m=a.flex_stiffness,
                                 point_spacing_m=0.5 * a.spacing_m) for n in WHEELS}
    outer = tires["fl"].outer_radius_m
    # Each wheel's contact damping as an implicit step would apply it: MuJoCo applies the tire's
    # force explicitly, and the soil's damping C on the unsprung mass m would overshoot every step
    # (C·dt/m ≈ 20 here) and make the wheel chatter; C from the wheel's last contact.
    unsprung_kg = v.strut_mass_kg + v.wheel_mass_kg
    damping = {n: 0.0 for n in WHEELS}

    config = (f'dt_s = {a.dt_s}\nsoil_every_ticks = {a.soil_every}\nlock_step_min_wheels = 4\nbackend = "cpu"\n'
              f'checkpoint_every_s = 0.0\nstats_period_s = 1000.0\nlock_step_timeout_s = 30.0\n' + t.toml())
    daemon = None
    if a.instance is None:
        daemon = vti.Daemon(config, vti_bin=a.vti, log_path=out / "daemon.log").start()
        instance = daemon.instance
    else:
        instance = a.instance
    surface = Surface(t)
    rows = []
    summary = {}
    try:
        client = daemon.client("mujoco-vehicle", 30.0) if daemon else vti.Client(instance, "mujoco-vehicle", 30.0)
        wheel_ids = {}
        start = None
        for n in WHEELS:
            reg = client.register()
            wheel_ids[n] = reg.wheel_id
            start = reg.start_tick if start is None else max(start, reg.start_tick)
        settle_ticks = round(a.settle_s / a.dt_s)
        lower_ticks = min(round(a.lower_s / a.dt_s), settle_ticks)
        max_ticks = round(a.max_seconds / a.dt_s)
        fz_window, pen_window, rut_window = [], [], []
        ruts = {n: 0.0 for n in WHEELS}
        energy_total = 0.0
        wall0 = time.perf_counter()
        tick = start
        k = 0
        driving_from_x = None
        for k in range(max_ticks):
            tick = start + k
            driving = k >= settle_ticks
            if k == settle_ticks and a.speed_m_s > 0 and a.torque_nm == 0.0:
                # Coast: the vehicle is launched at the start speed, its wheels rolling.
                data.qvel[0] = a.speed_m_s
                for n in WHEELS:
                    data.qvel[spin_v[n]] = a.speed_m_s / outer
            yaw = yaw_of(data.xquat[chassis])
            poses = {}
            vel6 = np.zeros(6)
            for n in WHEELS:
                b = ids[n]
                mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_BODY, b, vel6, 0)
                centre = tuple(float(c) for c in data.xpos[b])
                lin = tuple(float(c) for c in vel6[3:])
                omega = float(data.qvel[spin_v[n]])
                poses[n] = (centre, lin, float(data.qpos[spin_q[n]]), omega)
                client.send_state(wheel_ids[n], tick, centre, outer, v.wheel_width_m,
                                  orientation_wxyz=tuple(float(c) for c in data.xquat[b]), linear_velocity_m_s=lin,
                                  angular_velocity_rad_s=tuple(float(c) for c in vel6[:3]), sim_time_s=k * a.dt_s)
            forces = {}
            for n in WHEELS:
                p = client.wait_patch(wheel_ids[n], tick)
                ruts[n] = -float(surface.take(p).min())
                centre, lin, spin, omega = poses[n]
                params = vti.TractionParams(damping_scale=1.0 / (1.0 + damping[n] * a.dt_s / unsprung_kg))
                f = tires[n].contact(params, p, centre, lin, spin, omega, a.dt_s, yaw)
                damping[n] = f.damping_n_s_m
                forces[n] = f
                client.send_tire_contacts(wheel_ids[n], tick, f)
                data.xfrc_applied[ids[n], :3] = f.spindle_force_n
                if k < lower_ticks:
                    data.xfrc_applied[ids[n], 2] += 0.25 * v.mass_kg * 9.81 * (1.0 - k / lower_ticks)
                data.xfrc_applied[ids[n], 3:] = f.spindle_moment_nm
            energies = {n: client.wait_energy(wheel_ids[n], tick) for n in WHEELS}
            energy_total = max(e.energy_total_j for e in energies.values())
            # The drive: a speed controller with a torque limit on each wheel.
            vx = float(data.qvel[0])
            torque = 0.0
            if driving and a.torque_nm > 0:
                torque = float(np.clip(800.0 * (a.speed_m_s - vx), -a.torque_nm, a.torque_nm))
            for n in WHEELS:
                data.ctrl[act[n]] = torque
            mujoco.mj_step(model, data)
            x = float(data.qpos[0])
            if driving and driving_from_x is None:
                driving_from_x = x
            if not driving and k >= settle_ticks - round(0.2 / a.dt_s):
                fz_window.append([forces[n].spindle_force_n[2] for n in WHEELS])
                pen_window.append([-(poses[n][0][2] - outer) for n in WHEELS])
                rut_window.append([ruts[n] for n in WHEELS])
            if k % a.csv_every == 0:
                row = [k * a.dt_s, x, float(data.qpos[1]), float(data.qpos[2]), vx, torque, energy_total]
                for n in WHEELS:
                    f = forces[n]
                    row += [*f.spindle_force_n, f.spindle_moment_nm[1], -(poses[n][0][2] - outer), poses[n][3]]
                rows.append(row)
            if not a.quiet and k % 500 == 0:
                print(f"t = {k * a.dt_s:6.2f} s  x = {x:6.2f} m  v = {vx:5.2f} m/s  "
                      f"sum Fz = {sum(forces[n].spindle_force_n[2] for n in WHEELS):8.0f} N  "
                      f"energy = {energy_total:8.1f} J", flush=True)
            if driving and x - (driving_from_x or x) >= a.distance_m:
                break
            if driving and k > settle_ticks + 100 and vx < 0.02 and a.torque_nm == 0.0:
                break  # coasted to a stop
            if abs(x - t.x0_m - 0.5 * t.length_m) > 0.5 * t.length_m - 1.0:
                raise RuntimeError(f"the vehicle left the terrain at x = {x:.2f} m")
        wall = time.perf_counter() - wall0
        sim = (k + 1) * a.dt_s
        if not a.no_pictures:
            survey(client, wheel_ids, t, surface, tick + 1)
        for n in WHEELS:
            client.release(wheel_ids[n])
        client.close()
    finally:
        if daemon is not None:
            status = daemon.stop()
            if status not in (0, None):
                print(f"drive.py: the daemon exited with {status}; see {out / 'daemon.log'}", file=sys.stderr)

    header = ["time_s", "x_m", "y_m", "z_m", "vx_m_s", "drive_torque_nm", "energy_total_j"]
    for n in WHEELS:
        header += [f"{n}_fx_n", f"{n}_fy_n", f"{n}_fz_n", f"{n}_my_nm", f"{n}_sinkage_m", f"{n}_spin_rad_s"]
    with open(out / "motion.csv", "w") as f:
        f.write(",".join(header) + "\n")
        for r in rows:
            f.write(",".join(repr(float(c)) for c in r) + "\n")
    fz = np.mean(fz_window, axis=0) if fz_window else np.zeros(4)
    sink = np.mean(pen_window, axis=0) if pen_window else np.zeros(4)
    rut = np.mean(rut_window, axis=0) if rut_window else np.zeros(4)
    track_y = sorted({y for (_, y) in v.corners().values()})
    summary = {
        "soil": a.soil,
        "tire": a.tire,
        "mass_kg": v.mass_kg,
        "weight_n": v.mass_kg * 9.81,
        "settled_fz_n": dict(zip(WHEELS, map(float, fz))),
        "settled_sum_fz_n": float(fz.sum()),
        # The wheel's bottom below the undisturbed surface (tire deflection included) and the
        # soil's own depression under it (the deepest point of its patch).
        "settled_sinkage_m": dict(zip(WHEELS, map(float, sink))),
        "settled_rut_m": dict(zip(WHEELS, map(float, rut))),
        "distance_m": float(data.qpos[0]) - (driving_from_x if driving_from_x is not None else float(data.qpos[0])),
        "final_speed_m_s": float(data.qvel[0]),
        "start_speed_m_s": a.speed_m_s,
        "energy_total_j": energy_total,
        "simulated_s": sim,
        "ticks": k + 1,
        "wall_s": wall,
        "wall_per_simulated_s": wall / sim,
        "dt_s": a.dt_s,
        "soil_every_ticks": a.soil_every,
        "track_y_m": track_y,
        "terrain": {"origin_m": list(t.origin), "columns": list(t.columns), "spacing_m": t.spacing_m},
    }
    np.save(out / "surface.npy", surface.h)
    if not a.no_pictures:
        write_vtk(out / "terrain.vtk", t, surface.h)
        x_sec = float(data.qpos[0]) - 0.5 * a.distance_m if driving_from_x is not None else float(data.qpos[0])
        plot_rut(out / "rut.png", t, surface.h, track_y, x_sec,
                 f"ruts after {summary['distance_m']:.1f} m on {a.soil} ({a.tire} tires)")
        render(out / "vehicle.png", model, data, t, surface.h, depth)
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    if not a.quiet:
        print(f"drove {summary['distance_m']:.2f} m in {sim:.2f} s simulated ({wall / sim:.2f} s wall per simulated s); "
              f"settled: sum Fz {fz.sum():.0f} N vs weight {v.mass_kg * 9.81:.0f} N; outputs in {out}")
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except (vti.VtiError, RuntimeError, FileNotFoundError) as e:
        print(f"drive.py: {e}", file=sys.stderr)
        sys.exit(1)
