//! The paper's point-load stress sum (the CPU's [`crate::cpu::StressMethod::PointLoads`], kept
//! as the benchmark baseline).

/// A contact as a point load relative to the grid origin, f32 (for [`crate::cpu::StressMethod::PointLoads`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointLoad {
    pub x: f32,
    pub y: f32,
    /// Normal load into the soil, N.
    pub p: f32,
    pub qx: f32,
    pub qy: f32,
}

/// Stress at depth `z` of one column centre (x, y) from point loads, f32, all six components
/// (Fröhlich normal + Fröhlich-type tangential along each load's heading, as vti_soil::stress). Integer ν − 2
/// uses multiplications, as a straightforward implementation would.
// Not inlined: inlined into the row loop, LLVM's vectorisation of this loop ran ~10× slower.
#[inline(never)]
pub fn point_column_stress(nu: f32, loads: &[PointLoad], x: f32, y: f32, depths: &[f32], out: &mut [[f64; 6]]) {
    let m = nu - 2.0;
    match m {
        0.0 => point_sum(nu, loads, x, y, depths, out, |_| 1.0),
        1.0 => point_sum(nu, loads, x, y, depths, out, |c| c),
        2.0 => point_sum(nu, loads, x, y, depths, out, |c| c * c),
        3.0 => point_sum(nu, loads, x, y, depths, out, |c| c * c * c),
        4.0 => point_sum(nu, loads, x, y, depths, out, |c| (c * c) * (c * c)),
        _ => point_sum(nu, loads, x, y, depths, out, |c| c.powf(m)),
    }
}

#[inline(always)]
fn point_sum(nu: f32, loads: &[PointLoad], x: f32, y: f32, depths: &[f32], out: &mut [[f64; 6]], pow: impl Fn(f32) -> f32) {
    let k2pi = nu / (2.0 * std::f32::consts::PI);
    for (acc, &z) in out.iter_mut().zip(depths) {
        let (mut xx, mut yy, mut zz, mut xy, mut xz, mut yz) = (0.0f32, 0.0f32, 0.0f32, 0.0f32, 0.0f32, 0.0f32);
        for l in loads {
            let (dx, dy) = (x - l.x, y - l.y);
            let r2 = dx * dx + dy * dy + z * z;
            let inv_r = 1.0 / r2.sqrt();
            let (nx, ny, nz) = (dx * inv_r, dy * inv_r, z * inv_r);
            let mut s = l.p * pow(nz);
            if l.qx != 0.0 && l.qy != 0.0 {
                // Off the axes: the kernel along the traction's own heading (docs/PHYSICS.md §2.5).
                let q = l.qx.hypot(l.qy);
                let c = (nx * l.qx + ny * l.qy) / q;
                s += q * pow(c.abs()) * c.signum();
            } else if l.qx != 0.0 {
                s += l.qx * pow(nx.abs()) * nx.signum();
            } else if l.qy != 0.0 {
                s += l.qy * pow(ny.abs()) * ny.signum();
            }
            let sr = s * (k2pi / r2);
            xx += sr * nx * nx;
            yy += sr * ny * ny;
            zz += sr * nz * nz;
            xy += sr * nx * ny;
            xz += sr * nx * nz;
            yz += sr * ny * nz;
        }
        *acc = [xx, yy, zz, xy, xz, yz].map(|v| v as f64);
    }
}
