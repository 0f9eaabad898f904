//! Rust mirrors of the WGSL structs in shaders/common.wgsl. Every field is a 4-byte scalar, so
//! `#[repr(C)]` and WGSL agree on offsets; `tests/shaders.rs` checks each against naga's layout.

use bytemuck::{Pod, Zeroable};

/// Mirror of WGSL `Params` (the uniform of every stage).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable)]
pub struct Params {
    pub nx: u32,
    pub ny: u32,
    pub nz: u32,
    pub reach: u32,
    pub r_i0: u32,
    pub r_j0: u32,
    pub r_nx: u32,
    pub r_ny: u32,
    pub w_i0: u32,
    pub w_j0: u32,
    pub w_nx: u32,
    pub w_ny: u32,
    pub c_i0: u32,
    pub c_j0: u32,
    pub c_nx: u32,
    pub c_ny: u32,
    pub n_contacts: u32,
    pub driver: u32,
    pub overburden: u32,
    pub n_soils: u32,
    pub off_traction: u32,
    pub off_stress: u32,
    pub off_de: u32,
    pub off_adv: u32,
    pub off_col_de: u32,
    pub off_col_sink: u32,
    pub off_col_adv: u32,
    pub p_i0: u32,
    pub p_j0: u32,
    pub p_nx: u32,
    pub p_ny: u32,
    pub n_elements: u32,
    pub spacing_m: f32,
    pub layer_m: f32,
    pub dt_s: f32,
    pub area_m2: f32,
    pub nu: f32,
    pub footprint_m: f32,
    pub gravity: f32,
    /// Heading harmonics H of the tangential kernel (table entries of 12 + 6 (H − 1) floats).
    pub harmonics: u32,
}

/// Mirror of WGSL `Soil`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable)]
pub struct Soil {
    pub rho_s: f32,
    pub lambda: f32,
    pub kappa: f32,
    pub e_lambda: f32,
    pub sigma_ref: f32,
    pub tau_s: f32,
    pub shear_d: f32,
    pub cohesion_pa: f32,
    pub friction_rad: f32,
    pub janosi_k_m: f32,
    pub uscs: f32,
    /// 1 for the three-line law (then the four below and `k2` hold), 0 otherwise.
    pub three_line: f32,
    /// The three-line law's initial plastic void ratio, x₁, x₂, e₂ and k₂
    /// (`vti_soil::Recompression`).
    pub e_init: f32,
    pub x1: f32,
    pub x2: f32,
    pub e2: f32,
    pub k2: f32,
    pub _pad0: f32,
    pub _pad1: f32,
    pub _pad2: f32,
}

/// Mirror of WGSL `Contact`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable)]
pub struct Contact {
    pub x: f32,
    pub y: f32,
    pub fx: f32,
    pub fy: f32,
    pub fz: f32,
    pub _pad0: f32,
    pub _pad1: f32,
    pub _pad2: f32,
}

/// Floats per patch node in `patch_out`.
pub const PATCH_NODE_FLOATS: usize = 12;

/// A mirror struct's WGSL name, size, and (field, offset) pairs.
pub type Mirror = (&'static str, usize, Vec<(&'static str, usize)>);

/// Each mirror with its WGSL name, size and field offsets (for the layout test).
pub fn mirrors() -> Vec<Mirror> {
    use std::mem::offset_of;
    macro_rules! fields {
        ($t:ty; $($f:ident),*) => { vec![$((stringify!($f), offset_of!($t, $f))),*] };
    }
    vec![
        (
            "Params",
            size_of::<Params>(),
            fields!(Params; nx, ny, nz, reach, r_i0, r_j0, r_nx, r_ny, w_i0, w_j0, w_nx, w_ny, c_i0, c_j0, c_nx, c_ny,
                n_contacts, driver, overburden, n_soils, off_traction, off_stress, off_de, off_adv, off_col_de, off_col_sink,
                off_col_adv, p_i0, p_j0, p_nx, p_ny, n_elements, spacing_m, layer_m, dt_s, area_m2, nu, footprint_m, gravity, harmonics),
        ),
        (
            "Soil",
            size_of::<Soil>(),
            fields!(Soil; rho_s, lambda, kappa, e_lambda, sigma_ref, tau_s, shear_d, cohesion_pa, friction_rad, janosi_k_m, uscs, three_line, e_init, x1, x2, e2, k2, _pad0, _pad1, _pad2),
        ),
        ("Contact", size_of::<Contact>(), fields!(Contact; x, y, fx, fy, fz, _pad0, _pad1, _pad2)),
    ]
}

const _: () = assert!(size_of::<Params>() == 160);
const _: () = assert!(size_of::<Soil>() == 80);
const _: () = assert!(size_of::<Contact>() == 32);
