// Stage 5 — step report. One workgroup reduces the column region in a fixed order (strided
// sequential sums, then a tree): energy of the step, peak sinkage, elements advanced.
// Deterministic for a given region.

const RW: u32 = 256u;
var<workgroup> e_sum: array<f32, 256>;
var<workgroup> s_max: array<f32, 256>;
var<workgroup> a_sum: array<f32, 256>;

@compute @workgroup_size(256)
fn main(@builtin(local_invocation_id) lid: vec3<u32>) {
    let t = lid.x;
    let count = P.c_nx * P.c_ny;
    var e = 0.0;
    var s = 0.0;
    var a = 0.0;
    for (var c = t; c < count; c = c + RW) {
        e = e + work[P.off_col_de + c];
        s = max(s, work[P.off_col_sink + c]);
        a = a + work[P.off_col_adv + c];
    }
    e_sum[t] = e;
    s_max[t] = s;
    a_sum[t] = a;
    workgroupBarrier();
    for (var w = RW / 2u; w > 0u; w = w / 2u) {
        if (t < w) {
            e_sum[t] = e_sum[t] + e_sum[t + w];
            s_max[t] = max(s_max[t], s_max[t + w]);
            a_sum[t] = a_sum[t] + a_sum[t + w];
        }
        workgroupBarrier();
    }
    if (t == 0u) {
        work[0] = e_sum[0];
        work[1] = s_max[0];
        work[2] = a_sum[0];
        work[3] = 0.0;
    }
}
