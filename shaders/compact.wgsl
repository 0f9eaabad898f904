// Stage 3 — compaction. One invocation per element of the stress region: the driver stress and
// shear ratio from the stress tensor, then the visco-elasto-plastic law with stress memory,
// viscous lag and shear-induced compaction; mass-conserving thickness; the energy of the tick.
// Mirrors vti_soil::compaction::advance (f32 here, f64 on the CPU).

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let r = region_element(gid, nwg);
    if (!in_region(r)) {
        return;
    }
    let nz = P.nz;
    let t = r.t;
    let k = r.k;
    let i = r.i;
    let j = r.j;
    let n = P.n_elements;
    let e = (j * P.nx + i) * nz + k;
    let o = P.off_stress + 6u * t;
    let xx = work[o];
    let yy = work[o + 1u];
    let zz = work[o + 2u];
    let xy = work[o + 3u];
    let xz = work[o + 4u];
    let yz = work[o + 5u];
    var extra = 0.0;
    if (P.overburden != 0u) {
        let top = (j * P.nx + i) * nz;
        var above = 0.0;
        for (var q = 0u; q < k; q = q + 1u) {
            above = above + elem[5u * n + top + q];
        }
        extra = P.gravity * (above + 0.5 * elem[5u * n + e]);
    }
    let mean = (xx + yy + zz) / 3.0 + extra;
    var sigma = zz + extra;
    if (P.driver == 1u) {
        sigma = mean;
    }
    sigma = max(sigma, 0.0);
    let dev = 0.5 * ((xx - yy) * (xx - yy) + (yy - zz) * (yy - zz) + (zz - xx) * (zz - xx)) + 3.0 * (xy * xy + xz * xz + yz * yz);
    let tau_oct = SQRT2 / 3.0 * sqrt(max(dev, 0.0));
    var eta = 0.0;
    if (mean > 0.0) {
        eta = min(tau_oct / mean, SQRT2);
    }
    let sigma_last = elem[3u * n + e];
    if (sigma == 0.0 && sigma_last == 0.0) {
        work[P.off_de + t] = 0.0;
        work[P.off_adv + t] = 0.0;
        return;
    }
    let soil = soils[u32(elem[6u * n + e])];
    var rho_p = elem[n + e];
    let e_p = soil.rho_s / rho_p - 1.0;
    var ln_ratio = -1.0e30;
    if (sigma > 0.0) {
        ln_ratio = log(sigma / soil.sigma_ref);
    }
    let shift = soil.shear_d * max(eta, 0.0) * (1.0 + e_p) / (soil.lambda - soil.kappa);
    let log_eff = max(ln_ratio + shift, 0.0);
    let e_virgin_p = plastic_target(soil, log_eff);
    if (e_virgin_p < e_p) {
        let rho_target = soil.rho_s / (1.0 + e_virgin_p);
        var lag = 1.0;
        if (soil.tau_s > 0.0) {
            lag = 1.0 - exp(-P.dt_s / soil.tau_s);
        }
        rho_p = rho_p + (rho_target - rho_p) * lag;
    }
    let void_ratio = soil.rho_s / rho_p - 1.0 - soil.kappa * max(ln_ratio, 0.0);
    let rho = soil.rho_s / (1.0 + void_ratio);
    let h_new = elem[5u * n + e] / rho;
    // Plastic work at the stress that drives it + exact elastic work κ (m/ρ_s)(σ₂ − σ₁), σ ≥ σ_ref.
    let solid = elem[5u * n + e] / soil.rho_s;
    let e_p_new = soil.rho_s / rho_p - 1.0;
    let plastic = plastic_work_stress(soil, sigma, e_p, e_p_new, shift) * solid * (e_p - e_p_new);
    let elastic = soil.kappa * solid * (max(sigma, soil.sigma_ref) - max(sigma_last, soil.sigma_ref));
    let de = P.area_m2 * (plastic + elastic);
    elem[e] = rho;
    elem[n + e] = rho_p;
    elem[2u * n + e] = h_new;
    elem[3u * n + e] = sigma;
    elem[4u * n + e] = elem[4u * n + e] + de;
    work[P.off_de + t] = de;
    work[P.off_adv + t] = 1.0;
}

// The stress at which the plastic void change e_p -> e_p_new does its work (vti_soil
// compaction::plastic_work_stress, PHYSICS.md §3.5): the held sigma with a lag; without one, the
// logarithmic mean of sigma_pc before and after, brought back by e^-shift, at most sigma.
fn plastic_work_stress(soil: Soil, sigma: f32, e_p: f32, e_p_new: f32, shift: f32) -> f32 {
    if (e_p_new == e_p) {
        return 0.0;
    }
    if (soil.tau_s > 0.0) {
        return sigma;
    }
    let xa = preconsolidation_log(soil, e_p);
    let xb = preconsolidation_log(soil, e_p_new);
    let a = soil.sigma_ref * exp(xa);
    let b = soil.sigma_ref * exp(xb);
    var l = 0.5 * (a + b);
    if (abs(xb - xa) > 1.0e-4) {
        l = (b - a) / (xb - xa);
    }
    return min(l * exp(-shift), sigma);
}
