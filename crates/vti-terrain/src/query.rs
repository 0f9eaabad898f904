//! Queries of a stepped terrain: the stress at any point below the surface.

use crate::cpu::CpuBackend;
use vti_soil::Stress;

/// A stress query at a point that is not below the surface.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StressQueryError {
    #[error("stress at ({x}, {y}) m, {depth_m} m deep: the point must be finite and below the surface (depth > 0)")]
    BadPoint { x: f64, y: f64, depth_m: f64 },
}

impl CpuBackend {
    /// The wheel-induced stress tensor at world (x, y) and `depth_m` below the undisturbed
    /// surface (material depth, as the step takes it) from the loads of the last step: every
    /// loaded cell's tractions integrated exactly over the cell (docs/PHYSICS.md §2.4; a
    /// traction off the grid axes along its own heading, §2.5) with the concentration factor of
    /// that depth, and no influence-radius cut-off. Pa, compression positive; the driver stress
    /// is `vti_soil::Drive::driver_pa` of it. At an element's centre it is the step's stress to
    /// the tables' f32 rounding (and, off the axes, to the heading harmonics' truncation).
    pub fn stress_at(&self, x: f64, y: f64, depth_m: f64) -> Result<Stress, StressQueryError> {
        if !(x.is_finite() && y.is_finite() && depth_m.is_finite() && depth_m > 0.0) {
            return Err(StressQueryError::BadPoint { x, y, depth_m });
        }
        let cfg = self.terrain().grid();
        let integrator = vti_soil::CellIntegrator::new(cfg.nu_at(depth_m));
        let s = cfg.spacing_m;
        let mut out = Stress::default();
        for c in self.loaded_cells() {
            let (cx, cy) = (cfg.origin_m[0] + (c.i as f64 + 0.5) * s, cfg.origin_m[1] + (c.j as f64 + 0.5) * s);
            let inf = integrator.square(cx - x, cy - y, s, depth_m);
            let (qx, qy) = (c.shear_x_pa as f64, c.shear_y_pa as f64);
            if qx != 0.0 && qy != 0.0 {
                // Off the axes: the kernel along the traction's own heading, exactly.
                let q = qx.hypot(qy);
                out = out.add_scaled(c.normal_pa as f64, inf[0]);
                out = out.add_scaled(q, integrator.square_along(cx - x, cy - y, s, depth_m, [qx / q, qy / q]));
                continue;
            }
            for (k, t) in [c.normal_pa, c.shear_x_pa, c.shear_y_pa].into_iter().enumerate() {
                if t != 0.0 {
                    out = out.add_scaled(t as f64, inf[k]);
                }
            }
        }
        Ok(out)
    }
}
