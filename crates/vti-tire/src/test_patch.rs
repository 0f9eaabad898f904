//! A flat test patch.

use vti_client::{Patch, PatchHeader, PatchNode, PROTOCOL_VERSION};

/// A flat patch at z = 0 with uniform soil.
pub(crate) fn flat(k: f32) -> Patch {
    let (nx, ny) = (81u32, 41u32);
    let header = PatchHeader {
        version: PROTOCOL_VERSION,
        wheel_id: 0,
        tick: 0,
        origin_m: [-1.0, -0.5],
        height_datum_m: 0.0,
        spacing_m: 0.025,
        nx,
        ny,
        ..Default::default()
    };
    let node = PatchNode {
        height_m: 0.0,
        normal: [0.0, 0.0, 1.0],
        stiffness_pa_m: k,
        damping_pa_s_m: 0.0,
        cohesion_pa: 12.9e3,
        friction_angle_rad: 28f32.to_radians(),
        shear_modulus_k_m: 0.006,
        uscs: 10,
        _pad: [0; 3],
        surface_stress_pa: 0.0,
    };
    Patch { header, nodes: vec![node; (nx * ny) as usize] }
}
