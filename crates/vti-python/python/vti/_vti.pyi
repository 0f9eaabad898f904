"""Type hints of VTI's native module (crates/vti-python/src/lib.rs)."""

from typing import Optional, Sequence, Tuple, TypedDict

import numpy as np
import numpy.typing as npt

PROTOCOL_VERSION: int

Vec3 = Tuple[float, float, float] | Sequence[float]

class VtiError(Exception): ...
class NoDaemon(VtiError): ...
class VersionMismatch(VtiError): ...
class Timeout(VtiError): ...
class Refused(VtiError): ...
class Rejected(VtiError): ...
class Reconnected(VtiError): ...

class Registration:
    wheel_id: int
    start_tick: int
    spacing_m: float

class Energy:
    wheel_id: int
    tick: int
    energy_step_j: float
    energy_total_j: float
    power_w: float
    peak_sinkage_m: float
    soil_step: int

class RoadSamples(TypedDict):
    height_m: npt.NDArray[np.float64]
    dzdx: npt.NDArray[np.float64]
    dzdy: npt.NDArray[np.float64]
    stiffness_pa_m: npt.NDArray[np.float64]
    damping_pa_s_m: npt.NDArray[np.float64]
    cohesion_pa: npt.NDArray[np.float64]
    friction_angle_rad: npt.NDArray[np.float64]
    shear_modulus_k_m: npt.NDArray[np.float64]
    surface_stress_pa: npt.NDArray[np.float64]
    inside: npt.NDArray[np.bool_]

class Patch:
    """A wheel's heightmap patch; grid arrays are (ny, nx), node (j, i) at origin + (i, j)·spacing."""
    wheel_id: int
    tick: int
    soil_step: int
    contacts_tick: Optional[int]
    origin_m: Tuple[float, float]
    spacing_m: float
    shape: Tuple[int, int]
    height_m: npt.NDArray[np.float64]
    normal: npt.NDArray[np.float32]
    stiffness_pa_m: npt.NDArray[np.float32]
    damping_pa_s_m: npt.NDArray[np.float32]
    cohesion_pa: npt.NDArray[np.float32]
    friction_angle_rad: npt.NDArray[np.float32]
    shear_modulus_k_m: npt.NDArray[np.float32]
    uscs: npt.NDArray[np.uint8]
    surface_stress_pa: npt.NDArray[np.float32]
    def road(self, x: npt.NDArray[np.float64], y: npt.NDArray[np.float64]) -> RoadSamples: ...

class TractionParams:
    rubber_friction: float
    interlock_velocity_m_s: float
    unit_weight_n_m3: float
    damping_scale: float
    def __init__(
        self,
        rubber_friction: Optional[float] = None,
        interlock_velocity_m_s: Optional[float] = None,
        unit_weight_n_m3: Optional[float] = None,
        damping_scale: Optional[float] = None,
    ) -> None: ...

class TractionResult(TypedDict):
    force_on_soil_n: npt.NDArray[np.float64]
    penetration_m: npt.NDArray[np.float64]
    pressure_pa: npt.NDArray[np.float64]
    shear_pa: npt.NDArray[np.float64]
    slip_velocity_m_s: npt.NDArray[np.float64]

def traction(
    params: TractionParams,
    patch: Patch,
    position_m: npt.NDArray[np.float64],
    velocity_m_s: npt.NDArray[np.float64],
    area_m2: npt.NDArray[np.float64],
    shear_displacement_m: npt.NDArray[np.float64],
    dt_s: float,
) -> TractionResult: ...
def bulldozing_force(
    width_m: float, depth_m: float, unit_weight_n_m3: float, cohesion_pa: float, friction_angle_rad: float
) -> float: ...

class TireForces:
    spindle_force_n: Tuple[float, float, float]
    spindle_moment_nm: Tuple[float, float, float]
    max_penetration_m: float
    bulldozing_n: float
    damping_n_s_m: float
    position_m: npt.NDArray[np.float64]
    force_n: npt.NDArray[np.float32]
    area_m2: npt.NDArray[np.float32]
    def __len__(self) -> int: ...

class RigidTire:
    outer_radius_m: float
    width_m: float
    points: int
    def __init__(
        self,
        radius_m: Optional[float] = None,
        width_m: Optional[float] = None,
        lugs: Optional[int] = None,
        lug_height_m: Optional[float] = None,
        lug_width_m: Optional[float] = None,
        chevron_deg: Optional[float] = None,
        point_spacing_m: Optional[float] = None,
    ) -> None: ...
    def contact(
        self,
        params: TractionParams,
        patch: Patch,
        centre_m: Vec3,
        velocity_m_s: Vec3,
        spin_angle_rad: float,
        spin_rate_rad_s: float,
        dt_s: float,
        heading_rad: float = 0.0,
    ) -> TireForces: ...

class FlexTire:
    outer_radius_m: float
    width_m: float
    points: int
    max_deflection_m: float
    contact_length_m: float
    def __init__(
        self,
        radius_m: Optional[float] = None,
        width_m: Optional[float] = None,
        radial_stiffness_pa_m: Optional[float] = None,
        radial_damping_pa_s_m: Optional[float] = None,
        max_deflection_m: Optional[float] = None,
        point_spacing_m: Optional[float] = None,
    ) -> None: ...
    def contact(
        self,
        params: TractionParams,
        patch: Patch,
        centre_m: Vec3,
        velocity_m_s: Vec3,
        spin_angle_rad: float,
        spin_rate_rad_s: float,
        dt_s: float,
        heading_rad: float = 0.0,
    ) -> TireForces: ...

class Client:
    protocol_version: int
    def __init__(
        self, instance: str = "default", name: str = "python", timeout_s: float = 10.0, remote: Optional[str] = None
    ) -> None: ...
    @property
    def remote(self) -> bool: ...
    def register(self, wheel_id: Optional[int] = None) -> Registration: ...
    def release(self, wheel_id: int) -> None: ...
    def send_state(
        self,
        wheel_id: int,
        tick: int,
        position_m: Vec3,
        radius_m: float,
        width_m: float,
        orientation_wxyz: Sequence[float] = (1.0, 0.0, 0.0, 0.0),
        linear_velocity_m_s: Vec3 = (0.0, 0.0, 0.0),
        angular_velocity_rad_s: Vec3 = (0.0, 0.0, 0.0),
        sim_time_s: float = 0.0,
    ) -> None: ...
    def wait_patch(self, wheel_id: int, tick: int, timeout_s: Optional[float] = None) -> Patch: ...
    def send_contacts(
        self,
        wheel_id: int,
        tick: int,
        position_m: npt.NDArray[np.float64],
        force_n: npt.NDArray[np.float64],
        area_m2: npt.NDArray[np.float64],
        slip_velocity_m_s: Optional[npt.NDArray[np.float64]] = None,
    ) -> None: ...
    def send_tire_contacts(self, wheel_id: int, tick: int, forces: TireForces) -> None: ...
    def wait_energy(self, wheel_id: int, tick: int, timeout_s: Optional[float] = None) -> Energy: ...
    def received(self) -> Tuple[int, int]: ...
    def close(self) -> None: ...
    def __enter__(self) -> "Client": ...
    def __exit__(self, *exc: object) -> None: ...
