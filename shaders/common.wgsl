// VTI soil step on the GPU — declarations shared by every stage. The host prepends this file to
// each stage file (WGSL has no includes). Mirrors: crates/vti-gpu/src/layout.rs (checked by
// crates/vti-gpu/tests/shaders.rs).
//
// Buffers (structure-of-arrays in segments, n = elements, m = columns):
//   elem:  rho[n] | rho_p[n] | h[n] | sigma_last[n] | energy[n] | mass[n] | soil_index[n] (as f32)
//   cols:  sinkage[m] | energy[m] | power[m] | thickness0[m] | undisturbed_rel[m]
//   work:  report[4] | traction[3·window] | stress[6·region elements] | de[region elements]
//          | advanced[region elements] | col_de[col cells] | col_sink[col cells] | col_adv[col cells]
// Element e of column c is at c·nz + k; column c = j·nx + i.

struct Params {
    nx: u32,
    ny: u32,
    nz: u32,
    reach: u32,
    // Stress region (columns updated by the stress and compaction stages).
    r_i0: u32,
    r_j0: u32,
    r_nx: u32,
    r_ny: u32,
    // Load window (cells the contacts' bilinear stencils touch).
    w_i0: u32,
    w_j0: u32,
    w_nx: u32,
    w_ny: u32,
    // Column region (stress region ∪ last tick's, for clearing power).
    c_i0: u32,
    c_j0: u32,
    c_nx: u32,
    c_ny: u32,
    n_contacts: u32,
    driver: u32,
    overburden: u32,
    n_soils: u32,
    // Offsets (in 32-bit words) of the work segments.
    off_traction: u32,
    off_stress: u32,
    off_de: u32,
    off_adv: u32,
    off_col_de: u32,
    off_col_sink: u32,
    off_col_adv: u32,
    // Patch request (nodes over columns [p_i0, p_i0 + p_nx) × [p_j0, p_j0 + p_ny)).
    p_i0: u32,
    p_j0: u32,
    p_nx: u32,
    p_ny: u32,
    n_elements: u32,
    spacing_m: f32,
    layer_m: f32,
    dt_s: f32,
    area_m2: f32,
    nu: f32,
    footprint_m: f32,
    gravity: f32,
    // Heading harmonics H of the tangential kernel: entries of 12 + 6 (H − 1) floats.
    harmonics: u32,
}

// One soil of the palette (derived constants of vti_soil::SoilModel, f32).
struct Soil {
    rho_s: f32,
    lambda: f32,
    kappa: f32,
    e_lambda: f32,
    sigma_ref: f32,
    tau_s: f32,
    shear_d: f32,
    cohesion_pa: f32,
    friction_rad: f32,
    janosi_k_m: f32,
    uscs: f32,
    // The three-line law (three_line = 1): initial plastic void ratio, x1, x2, e2, k2.
    three_line: f32,
    e_init: f32,
    x1: f32,
    x2: f32,
    e2: f32,
    k2: f32,
    _pad0: f32,
    _pad1: f32,
    _pad2: f32,
}

// The plastic target at x = ln(sigma/sigma_ref) >= 0 (vti_soil CompressionLine::plastic_target):
// the virgin line's rebound label, or the three-line law's initial state up to x1 and its
// recompression segment up to x2.
fn plastic_target(soil: Soil, x: f32) -> f32 {
    if (soil.three_line != 0.0) {
        if (x <= soil.x1) {
            return soil.e_init;
        }
        if (x <= soil.x2) {
            return soil.e2 - (soil.k2 - soil.kappa) * x;
        }
    }
    return soil.e_lambda - (soil.lambda - soil.kappa) * x;
}

// ln(sigma_pc/sigma_ref) of the rebound line e_p (CompressionLine::preconsolidation_log).
fn preconsolidation_log(soil: Soil, e_p: f32) -> f32 {
    let virgin = (soil.e_lambda - e_p) / (soil.lambda - soil.kappa);
    if (soil.three_line != 0.0) {
        if (e_p >= soil.e_init) {
            return soil.x1;
        }
        if (virgin < soil.x2) {
            return (soil.e2 - e_p) / (soil.k2 - soil.kappa);
        }
    }
    return virgin;
}

// The slope of the loading line at x = ln(sigma/sigma_ref): k2 on the three-line law's
// recompression segment, lambda on the virgin line.
fn loading_slope(soil: Soil, x: f32) -> f32 {
    if (soil.three_line != 0.0 && x < soil.x2) {
        return soil.k2;
    }
    return soil.lambda;
}

// A contact relative to the grid origin: position (m) and force on the soil (N).
struct Contact {
    x: f32,
    y: f32,
    fx: f32,
    fy: f32,
    fz: f32,
    _pad0: f32,
    _pad1: f32,
    _pad2: f32,
}

@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read_write> elem: array<f32>;
@group(0) @binding(2) var<storage, read_write> cols: array<f32>;
@group(0) @binding(3) var<storage, read_write> tables: array<f32>;
@group(0) @binding(4) var<storage, read_write> soils: array<Soil>;
@group(0) @binding(5) var<storage, read_write> contacts: array<Contact>;
@group(0) @binding(6) var<storage, read_write> work: array<f32>;
@group(0) @binding(7) var<storage, read_write> patch_out: array<f32>;

const WG: u32 = 64u;
const SQRT2: f32 = 1.4142135623730951;

fn n_cols() -> u32 {
    return P.nx * P.ny;
}

// Invocation index from a 2-D dispatch of WG-wide workgroups (x fastest, 65535 groups per axis).
fn flat_id(gid: vec3<u32>, nwg: vec3<u32>) -> u32 {
    return gid.x + gid.y * nwg.x * WG;
}

// An element of the stress region (r_i0, r_j0, r_nx, r_ny; every layer), as the stress and
// compaction stages index it: flat index t (layer fastest), layer k, column (i, j).
struct RegionElement {
    t: u32,
    k: u32,
    i: u32,
    j: u32,
}

// The stress region's element of this invocation (past the region's end when !in_region).
fn region_element(gid: vec3<u32>, nwg: vec3<u32>) -> RegionElement {
    let t = flat_id(gid, nwg);
    let col = t / P.nz;
    return RegionElement(t, t % P.nz, P.r_i0 + col % P.r_nx, P.r_j0 + col / P.r_nx);
}

fn in_region(r: RegionElement) -> bool {
    return r.t < P.r_nx * P.r_ny * P.nz;
}
