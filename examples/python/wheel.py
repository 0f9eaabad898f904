#!/usr/bin/env python3
"""A tire model in Python: drives one wheel against a running VTI daemon over iceoryx2.

Uses only the iceoryx2 package from PyPI (0.10.0) and ctypes mirrors of the wire types of
docs/PROTOCOL.md. Each tick: wheel state -> patch -> contacts (a 4 x 4 footprint pressing the
soil) -> soil energy. Usage: wheel.py [--instance NAME] [--ticks N]
Exits non-zero, with a message, if the daemon is not there or something comes back wrong.
"""

import argparse
import ctypes
import os
import sys
import time

import iceoryx2 as iox2

PROTOCOL_VERSION = 3
TOTAL_WHEEL_ID = 0xFFFFFFFF


def wire(name):
    """Class decorator: the iceoryx2 type name of a wire type."""
    def deco(cls):
        cls.type_name = staticmethod(lambda: name)
        return cls
    return deco


@wire("vti::WheelState")
class WheelState(ctypes.Structure):
    _fields_ = [("version", ctypes.c_uint32), ("wheel_id", ctypes.c_uint32), ("tick", ctypes.c_uint64),
                ("sim_time_s", ctypes.c_double), ("position_m", ctypes.c_double * 3),
                ("orientation_wxyz", ctypes.c_double * 4), ("linear_velocity_m_s", ctypes.c_double * 3),
                ("angular_velocity_rad_s", ctypes.c_double * 3), ("radius_m", ctypes.c_double),
                ("width_m", ctypes.c_double)]


@wire("vti::ContactHeader")
class ContactHeader(ctypes.Structure):
    _fields_ = [("version", ctypes.c_uint32), ("wheel_id", ctypes.c_uint32), ("tick", ctypes.c_uint64),
                ("count", ctypes.c_uint32), ("_pad", ctypes.c_uint32)]


@wire("vti::ContactPoint")
class ContactPoint(ctypes.Structure):
    _fields_ = [("position_m", ctypes.c_double * 3), ("force_n", ctypes.c_float * 3),
                ("area_m2", ctypes.c_float), ("slip_velocity_m_s", ctypes.c_float * 2)]


@wire("vti::PatchHeader")
class PatchHeader(ctypes.Structure):
    _fields_ = [("version", ctypes.c_uint32), ("wheel_id", ctypes.c_uint32), ("tick", ctypes.c_uint64),
                ("origin_m", ctypes.c_double * 2), ("height_datum_m", ctypes.c_double),
                ("spacing_m", ctypes.c_double), ("nx", ctypes.c_uint32), ("ny", ctypes.c_uint32),
                ("soil_step", ctypes.c_uint64), ("contacts_tick", ctypes.c_uint64)]


@wire("vti::PatchNode")
class PatchNode(ctypes.Structure):
    _fields_ = [("height_m", ctypes.c_float), ("normal", ctypes.c_float * 3), ("stiffness_pa_m", ctypes.c_float),
                ("damping_pa_s_m", ctypes.c_float), ("cohesion_pa", ctypes.c_float),
                ("friction_angle_rad", ctypes.c_float), ("shear_modulus_k_m", ctypes.c_float),
                ("uscs", ctypes.c_uint8), ("_pad", ctypes.c_uint8 * 3), ("surface_stress_pa", ctypes.c_float)]


@wire("vti::SoilEnergy")
class SoilEnergy(ctypes.Structure):
    _fields_ = [("version", ctypes.c_uint32), ("wheel_id", ctypes.c_uint32), ("tick", ctypes.c_uint64),
                ("energy_step_j", ctypes.c_double), ("energy_total_j", ctypes.c_double),
                ("power_w", ctypes.c_double), ("peak_sinkage_m", ctypes.c_double),
                ("soil_step", ctypes.c_uint64)]


@wire("vti::ControlRequest")
class ControlRequest(ctypes.Structure):
    _fields_ = [("version", ctypes.c_uint32), ("kind", ctypes.c_uint32), ("request_id", ctypes.c_uint64),
                ("node_id", ctypes.c_uint64 * 2), ("pid", ctypes.c_uint32), ("wheel_id", ctypes.c_uint32),
                ("client_name", ctypes.c_uint8 * 32), ("path", ctypes.c_uint8 * 128)]


@wire("vti::ControlReply")
class ControlReply(ctypes.Structure):
    _fields_ = [("version", ctypes.c_uint32), ("kind", ctypes.c_uint32), ("request_id", ctypes.c_uint64),
                ("node_id", ctypes.c_uint64 * 2), ("status", ctypes.c_uint32), ("wheel_id", ctypes.c_uint32),
                ("tick", ctypes.c_uint64), ("values", ctypes.c_double * 4), ("message", ctypes.c_uint8 * 120)]


SIZES = {WheelState: 144, ContactHeader: 24, ContactPoint: 48, PatchHeader: 72, PatchNode: 44,
         SoilEnergy: 56, ControlRequest: 200, ControlReply: 200}


def fail(msg):
    print(f"wheel.py: {msg}", file=sys.stderr)
    sys.exit(1)


class Daemon:
    """The services of one daemon instance, opened (never created) by this client."""

    def __init__(self, instance, timeout_s):
        iox2.set_log_level_from_env_or(iox2.LogLevel.Error)
        self.node = iox2.NodeBuilder.new().create(iox2.ServiceType.Ipc)
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                self._open(instance)
                return
            except Exception as e:  # the daemon is not up yet
                if time.monotonic() > deadline:
                    fail(f"no VTI daemon serves instance '{instance}' (waited {timeout_s} s): {e}")
                time.sleep(0.05)

    def _open(self, instance):
        self.instance = instance

        def ps(topic, payload, header=None):
            b = self.node.service_builder(iox2.ServiceName.new(f"vti/{instance}/{topic}")).publish_subscribe(payload)
            if header is not None:
                b = b.user_header(header)
            return b.open()

        def ev(topic):
            return self.node.service_builder(iox2.ServiceName.new(f"vti/{instance}/{topic}")).event().open()

        self.req = ps("control/request", ControlRequest).publisher_builder().create()
        self.rep = ps("control/reply", ControlReply).subscriber_builder().create()
        self.state = ps("wheel_state", WheelState).publisher_builder().create()
        self.contacts = (ps("contacts", iox2.Slice[ContactPoint], ContactHeader)
                         .publisher_builder().initial_max_slice_len(4096).create())
        self.energy = ps("energy", SoilEnergy).subscriber_builder().create()
        self.wake = ev("wake/daemon").notifier_builder().create()
        self.ps = ps
        # The daemon creates its services first and its ports after them; its last port is its
        # notifier on wake/clients (docs/PROTOCOL.md). Until it exists a request could reach no
        # subscriber and be lost: not connected yet.
        dc = ev("wake/clients").dynamic_config
        dc = dc() if callable(dc) else dc
        n = dc.number_of_notifiers
        if (n() if callable(n) else n) < 1:
            raise RuntimeError("the daemon is still starting")

    def open_patch(self, wheel):
        """Each wheel's patches come on its own service, patch/<wheel_id>."""
        self.patch = self.ps(f"patch/{wheel}", iox2.Slice[PatchNode], PatchHeader).subscriber_builder().create()

    def node_id(self):
        v = self.node.id.value
        return (v & 0xFFFFFFFFFFFFFFFF, v >> 64)

    def request(self, kind, wheel, request_id, timeout_s=10.0):
        r = ControlRequest(version=PROTOCOL_VERSION, kind=kind, request_id=request_id, pid=os.getpid(), wheel_id=wheel)
        r.node_id[0], r.node_id[1] = self.node_id()
        for i, b in enumerate(b"python-wheel"):
            r.client_name[i] = b
        self.req.send_copy(r)
        self.wake.notify()
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            s = self.rep.receive()
            if s is None:
                time.sleep(0.0005)
                continue
            p = s.payload().contents
            mine = (p.node_id[0], p.node_id[1]) == self.node_id() and p.request_id == request_id
            status, wheel_id, tick, msg = p.status, p.wheel_id, p.tick, bytes(p.message).split(b"\0")[0].decode()
            s.delete()
            if mine:
                if status != 0:
                    fail(f"the daemon refused request {kind}: status {status}: {msg}")
                return wheel_id, tick
        fail(f"no reply to request {kind} within {timeout_s} s")

    def wait(self, sub, accept, what, timeout_s=10.0):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            s = sub.receive()
            if s is None:
                time.sleep(0.0002)
                continue
            got = accept(s)
            s.delete()
            if got is not None:
                return got
        fail(f"timed out waiting for {what}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--instance", default="default")
    ap.add_argument("--ticks", type=int, default=300)
    ap.add_argument("--x0", type=float, default=0.3)
    ap.add_argument("--y0", type=float, default=0.5)
    ap.add_argument("--connect-timeout-s", type=float, default=20.0)
    a = ap.parse_args()
    for t, n in SIZES.items():
        if ctypes.sizeof(t) != n:
            fail(f"{t.__name__} is {ctypes.sizeof(t)} bytes, the protocol says {n}")

    d = Daemon(a.instance, a.connect_timeout_s)
    # Register, any free wheel; the reply's tick is the first tick this wheel takes part in.
    wheel, start = d.request(1, TOTAL_WHEEL_ID, 1)
    d.open_patch(wheel)
    total, sinkage = 0.0, 0.0
    for k in range(start, start + a.ticks):
        x, y = a.x0 + 0.002 * (k - start), a.y0
        ws = WheelState(version=PROTOCOL_VERSION, wheel_id=wheel, tick=k, sim_time_s=0.05 * k, radius_m=0.3, width_m=0.2)
        ws.position_m[0], ws.position_m[1], ws.position_m[2] = x, y, 0.3
        ws.orientation_wxyz[0] = 1.0
        d.state.send_copy(ws)
        d.wake.notify()

        def patch_of(s):
            h = s.user_header().contents
            if h.wheel_id != wheel or h.tick < k:
                return None
            n = s.payload()
            # slice length is in elements here; the header's nx*ny is the contract
            if h.nx * h.ny == 0 or n.len() < h.nx * h.ny:
                fail(f"tick {k}: patch of {n.len()} nodes for {h.nx} x {h.ny}")
            i = min(h.nx - 1, max(0, round((x - h.origin_m[0]) / h.spacing_m)))
            j = min(h.ny - 1, max(0, round((y - h.origin_m[1]) / h.spacing_m)))
            node = n[j * h.nx + i]
            return (h.height_datum_m + node.height_m, node.stiffness_pa_m, node.uscs)

        height, stiffness, uscs = d.wait(d.patch, patch_of, f"the patch of tick {k}")
        if stiffness <= 0.0 or uscs != 10:
            fail(f"tick {k}: odd patch node: stiffness {stiffness}, uscs {uscs}")
        if k - start > 10 and height > -0.5 * sinkage:
            fail(f"tick {k}: the surface under the wheel did not sink ({height} m after {sinkage} m)")

        sample = d.contacts.loan_slice_uninit(16)
        h = sample.user_header().contents
        h.version, h.wheel_id, h.tick, h.count, h._pad = PROTOCOL_VERSION, wheel, k, 16, 0
        pts = sample.payload()
        for i in range(16):
            p = ContactPoint(area_m2=9e-4)
            p.position_m[0], p.position_m[1] = x - 0.045 + 0.03 * (i % 4), y - 0.045 + 0.03 * (i // 4)
            p.force_n[2] = -120.0
            pts[i] = p
        sample.assume_init().send()
        d.wake.notify()

        def energy_of(s):
            e = s.payload().contents
            return (e.energy_total_j, e.peak_sinkage_m) if e.wheel_id == wheel and e.tick >= k else None

        new_total, sinkage = d.wait(d.energy, energy_of, f"the energy of tick {k}")
        if new_total < total - 1e-9:
            fail(f"tick {k}: total energy went down ({new_total} < {total})")
        total = new_total
    d.request(2, wheel, 2)  # Release
    print(f"wheel.py: {a.ticks} ticks on wheel {wheel}, soil energy {total:.3f} J, peak sinkage {sinkage * 1e3:.2f} mm")


if __name__ == "__main__":
    main()
