// Stage 2 — subsoil stress. One invocation per element of the stress region: the sum over the
// load window of the exact cell-integrated influence tables (one quadrant, mirrored by sign
// flips) times each cell's tractions, all six tensor components; a traction off the grid axes
// adds the heading harmonics (docs/PHYSICS.md §2.5). Mirrors vti_terrain::cpu::column_stress.

// A tangential kernel's six components at table entry `b` (the x kernel, or a heading
// harmonic's cosine table), weighted by `w`: mirroring x flips xx, yy, zz, yz; mirroring y
// flips xy, yz.
fn tangential(s: ptr<function, array<f32, 6>>, b: u32, w: f32, sx: f32, sy: f32) {
    (*s)[0] = (*s)[0] + w * tables[b] * sx;
    (*s)[1] = (*s)[1] + w * tables[b + 1u] * sx;
    (*s)[2] = (*s)[2] + w * tables[b + 2u] * sx;
    (*s)[3] = (*s)[3] + w * tables[b + 3u] * sy;
    (*s)[4] = (*s)[4] + w * tables[b + 4u];
    (*s)[5] = (*s)[5] + w * tables[b + 5u] * sx * sy;
}

// The same kernel with the axes exchanged (the y kernel, a harmonic's sine partner), read at
// the exchanged offset's entry `b`: T_y(di, dj) = T_xᵀ(dj, di).
fn transposed(s: ptr<function, array<f32, 6>>, b: u32, w: f32, sx: f32, sy: f32) {
    (*s)[0] = (*s)[0] + w * tables[b + 1u] * sy;
    (*s)[1] = (*s)[1] + w * tables[b] * sy;
    (*s)[2] = (*s)[2] + w * tables[b + 2u] * sy;
    (*s)[3] = (*s)[3] + w * tables[b + 3u] * sx;
    (*s)[4] = (*s)[4] + w * tables[b + 5u] * sx * sy;
    (*s)[5] = (*s)[5] + w * tables[b + 4u];
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let r = region_element(gid, nwg);
    if (!in_region(r)) {
        return;
    }
    let nz = P.nz;
    let t = r.t;
    let k = r.k;
    let i = i32(r.i);
    let j = i32(r.j);
    let side = P.reach + 1u;
    // The harmonics' entries follow all base entries (vti_terrain::tables), 6 (H − 1) each.
    let hs = 6u * (P.harmonics - 1u);
    let h0 = side * side * nz * 12u;
    let reach = i32(P.reach);
    var s: array<f32, 6>;
    for (var c = 0u; c < 6u; c = c + 1u) {
        s[c] = 0.0;
    }
    for (var w = 0u; w < P.w_nx * P.w_ny; w = w + 1u) {
        let o = P.off_traction + 3u * w;
        let tn = work[o];
        let tx = work[o + 1u];
        let ty = work[o + 2u];
        if (tn == 0.0 && tx == 0.0 && ty == 0.0) {
            continue;
        }
        let di = i - i32(P.w_i0 + w % P.w_nx);
        let dj = j - i32(P.w_j0 + w / P.w_nx);
        if (abs(di) > reach || abs(dj) > reach) {
            continue;
        }
        let adi = u32(abs(di));
        let adj = u32(abs(dj));
        let sx = select(1.0, -1.0, di < 0);
        let sy = select(1.0, -1.0, dj < 0);
        let b = ((adi * side + adj) * nz + k) * 12u;
        // Normal load: mirroring x flips xy, xz; mirroring y flips xy, yz.
        s[0] = s[0] + tn * tables[b];
        s[1] = s[1] + tn * tables[b + 1u];
        s[2] = s[2] + tn * tables[b + 2u];
        s[3] = s[3] + tn * tables[b + 3u] * sx * sy;
        s[4] = s[4] + tn * tables[b + 4u] * sx;
        s[5] = s[5] + tn * tables[b + 5u] * sy;
        tangential(&s, b + 6u, tx, sx, sy);
        if (ty == 0.0) {
            continue;
        }
        transposed(&s, ((adj * side + adi) * nz + k) * 12u + 6u, ty, sx, sy);
        if (P.harmonics == 1u || tx == 0.0) {
            continue;
        }
        // Off the axes: harmonic k = 2h + 1 weighs its cosine table c_k = |Q| cos kθ − Q_x and
        // its transpose s_k = |Q| sin kθ sin(kπ/2) − Q_y (vti_soil::stress::heading_weights).
        let m = length(vec2<f32>(tx, ty));
        let c1 = tx / m;
        let s1 = ty / m;
        let c2 = c1 * c1 - s1 * s1;
        let s2 = 2.0 * c1 * s1;
        var re = c1;
        var im = s1;
        for (var h = 1u; h < P.harmonics; h = h + 1u) {
            let r = re * c2 - im * s2;
            im = re * s2 + im * c2;
            re = r;
            let sign = select(1.0, -1.0, h % 2u == 1u);
            let wc = m * re - tx;
            let ws = sign * m * im - ty;
            tangential(&s, h0 + ((adi * side + adj) * nz + k) * hs + 6u * (h - 1u), wc, sx, sy);
            transposed(&s, h0 + ((adj * side + adi) * nz + k) * hs + 6u * (h - 1u), ws, sx, sy);
        }
    }
    let o = P.off_stress + 6u * t;
    for (var c = 0u; c < 6u; c = c + 1u) {
        work[o + c] = s[c];
    }
}
