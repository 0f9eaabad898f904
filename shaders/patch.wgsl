// Stage 6 — heightmap patch. One invocation per node (a column centre) of the requested patch:
// height relative to the terrain datum, unit normal from central differences, contact stiffness
// k = 1 / Σ h_k I_k / M_k and damping k·τ_c, the top soil's traction properties and the
// surface element's current driver stress.
// Mirrors vti_terrain::patch::extract and Terrain::contact_stiffness. 12 floats per node.

fn height_rel(i: u32, j: u32) -> f32 {
    let m = n_cols();
    let c = j * P.nx + i;
    return cols[4u * m + c] - cols[c];
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let t = flat_id(gid, nwg);
    if (t >= P.p_nx * P.p_ny) {
        return;
    }
    let i = P.p_i0 + t % P.p_nx;
    let j = P.p_j0 + t / P.p_nx;
    let ia = select(i - 1u, 0u, i == 0u);
    let ib = min(i + 1u, P.nx - 1u);
    let ja = select(j - 1u, 0u, j == 0u);
    let jb = min(j + 1u, P.ny - 1u);
    let dzdx = (height_rel(ib, j) - height_rel(ia, j)) / (f32(ib - ia) * P.spacing_m);
    let dzdy = (height_rel(i, jb) - height_rel(i, ja)) / (f32(jb - ja) * P.spacing_m);
    let nrm = normalize(vec3<f32>(-dzdx, -dzdy, 1.0));
    let n = P.n_elements;
    let nz = P.nz;
    let base = (j * P.nx + i) * nz;
    var compliance = 0.0;
    for (var k = 0u; k < nz; k = k + 1u) {
        let e = base + k;
        let soil = soils[u32(elem[6u * n + e])];
        let z = (f32(k) + 0.5) * P.layer_m;
        let c = z / sqrt(P.footprint_m * P.footprint_m + z * z);
        let influence = 1.0 - pow(c, P.nu);
        let sigma_last = elem[3u * n + e];
        let sigma = max(sigma_last, soil.sigma_ref);
        let void_ratio = soil.rho_s / elem[e] - 1.0;
        let e_p = soil.rho_s / elem[n + e] - 1.0;
        let sigma_pc = soil.sigma_ref * exp(preconsolidation_log(soil, e_p));
        var slope = soil.kappa;
        if (sigma_last >= sigma_pc * (1.0 - 1.0e-3)) {
            slope = loading_slope(soil, log(sigma / soil.sigma_ref));
        }
        let modulus = (1.0 + void_ratio) * sigma / slope;
        compliance = compliance + elem[2u * n + e] * influence / modulus;
    }
    let stiffness = 1.0 / compliance;
    let top = soils[u32(elem[6u * n + base])];
    let o = 12u * t;
    patch_out[o] = height_rel(i, j);
    patch_out[o + 1u] = nrm.x;
    patch_out[o + 2u] = nrm.y;
    patch_out[o + 3u] = nrm.z;
    patch_out[o + 4u] = stiffness;
    patch_out[o + 5u] = stiffness * top.tau_s;
    patch_out[o + 6u] = top.cohesion_pa;
    patch_out[o + 7u] = top.friction_rad;
    patch_out[o + 8u] = top.janosi_k_m;
    patch_out[o + 9u] = top.uscs;
    patch_out[o + 10u] = elem[3u * n + base];
    patch_out[o + 11u] = 0.0;
}
