// Stage 4 — columns. One invocation per column of the column region: new sinkage from the
// element thicknesses (mass conservation already in them), the column's energy and power.
// Columns outside the stress region (updated last tick, not now) get zero power.

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let t = flat_id(gid, nwg);
    if (t >= P.c_nx * P.c_ny) {
        return;
    }
    let i = P.c_i0 + t % P.c_nx;
    let j = P.c_j0 + t / P.c_nx;
    let c = j * P.nx + i;
    let m = n_cols();
    let nz = P.nz;
    let n = P.n_elements;
    let inside = i >= P.r_i0 && i < P.r_i0 + P.r_nx && j >= P.r_j0 && j < P.r_j0 + P.r_ny;
    var de = 0.0;
    var adv = 0.0;
    var sink = 0.0;
    if (inside) {
        let rc = (j - P.r_j0) * P.r_nx + (i - P.r_i0);
        var h = 0.0;
        for (var k = 0u; k < nz; k = k + 1u) {
            h = h + elem[2u * n + c * nz + k];
            de = de + work[P.off_de + rc * nz + k];
            adv = adv + work[P.off_adv + rc * nz + k];
        }
        sink = cols[3u * m + c] - h;
        cols[c] = sink;
        cols[m + c] = cols[m + c] + de;
    }
    cols[2u * m + c] = de / P.dt_s;
    work[P.off_col_de + t] = de;
    work[P.off_col_sink + t] = sink;
    work[P.off_col_adv + t] = adv;
}
