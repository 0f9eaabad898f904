// Stage 1 — load distribution. One invocation per cell of the load window: it gathers, in
// contact order, the bilinear (cloud-in-cell) shares of every contact whose stencil covers it,
// and writes the cell's tractions (normal into the soil, shear x, shear y; Pa). A gather keeps
// the sum deterministic without float atomics. Mirrors vti_terrain::loads::LoadGrid.

fn stencil(g_in: f32, n: u32) -> vec3<f32> {
    let g = clamp(g_in, 0.0, f32(n - 1u));
    let i0 = min(u32(floor(g)), n - 2u);
    return vec3<f32>(f32(i0), f32(i0 + 1u), g - f32(i0));
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let t = flat_id(gid, nwg);
    if (t >= P.w_nx * P.w_ny) {
        return;
    }
    let ci = P.w_i0 + t % P.w_nx;
    let cj = P.w_j0 + t / P.w_nx;
    var f = vec3<f32>(0.0, 0.0, 0.0);
    for (var c = 0u; c < P.n_contacts; c = c + 1u) {
        let k = contacts[c];
        let sx = stencil(k.x / P.spacing_m - 0.5, P.nx);
        let sy = stencil(k.y / P.spacing_m - 0.5, P.ny);
        var wx = 0.0;
        if (f32(ci) == sx.x) {
            wx = 1.0 - sx.z;
        } else if (f32(ci) == sx.y) {
            wx = sx.z;
        }
        var wy = 0.0;
        if (f32(cj) == sy.x) {
            wy = 1.0 - sy.z;
        } else if (f32(cj) == sy.y) {
            wy = sy.z;
        }
        let w = wx * wy;
        if (w != 0.0) {
            f = f + w * vec3<f32>(k.fx, k.fy, k.fz);
        }
    }
    let o = P.off_traction + 3u * t;
    work[o] = -f.z / P.area_m2;
    work[o + 1u] = f.x / P.area_m2;
    work[o + 2u] = f.y / P.area_m2;
}
