"""VTI's Python client: drive wheels on a running VTI daemon (`vti serve`).

Everything that loops over patch nodes or contact points runs in Rust; Python sees numpy arrays.

    import vti
    with vti.Client("default", "my-tire") as c:
        w = c.register().wheel_id
        tire = vti.RigidTire()
        params = vti.TractionParams()
        for tick in range(100):
            c.send_state(w, tick, (0.5, 0.5, 0.6), tire.outer_radius_m, tire.width_m)
            patch = c.wait_patch(w, tick)
            forces = tire.contact(params, patch, (0.5, 0.5, 0.6), (0, 0, 0), 0.0, 0.0, 0.05)
            c.send_tire_contacts(w, tick, forces)
            energy = c.wait_energy(w, tick)

Errors the daemon reports come as `VtiError` subclasses carrying its reason: `NoDaemon`,
`VersionMismatch`, `Timeout`, `Refused`, `Rejected`, `Reconnected`; bad arguments as
`ValueError`. The wire contract is docs/PROTOCOL.md of the VTI repository.
"""

from .daemon import Daemon, find_vti
from ._vti import (
    PROTOCOL_VERSION,
    Client,
    Energy,
    FlexTire,
    NoDaemon,
    Patch,
    Reconnected,
    Refused,
    Registration,
    Rejected,
    RigidTire,
    Timeout,
    TireForces,
    TractionParams,
    VersionMismatch,
    VtiError,
    bulldozing_force,
    traction,
)

__all__ = [
    "PROTOCOL_VERSION",
    "Client",
    "Daemon",
    "Energy",
    "FlexTire",
    "NoDaemon",
    "Patch",
    "Reconnected",
    "Refused",
    "Registration",
    "Rejected",
    "RigidTire",
    "Timeout",
    "TireForces",
    "TractionParams",
    "VersionMismatch",
    "VtiError",
    "bulldozing_force",
    "find_vti",
    "traction",
]
