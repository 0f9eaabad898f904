//! The latest patch of a wheel and the STI-style road query on it: height, slopes and soil
//! properties at a world (x, y), bilinear in the four surrounding nodes.

use vti_protocol::{PatchHeader, PatchNode};

/// The latest patch received for a wheel.
#[derive(Debug, Clone, PartialEq)]
pub struct Patch {
    pub header: PatchHeader,
    pub nodes: Vec<PatchNode>,
}

/// What the road query returns at a point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoadSample {
    /// World height of the current surface, m.
    pub height_m: f64,
    /// Slopes dz/dx and dz/dy.
    pub dzdx: f64,
    pub dzdy: f64,
    /// Soil properties, bilinear (USCS of the nearest node).
    pub stiffness_pa_m: f64,
    pub damping_pa_s_m: f64,
    pub cohesion_pa: f64,
    pub friction_angle_rad: f64,
    pub shear_modulus_k_m: f64,
    pub uscs: u8,
    /// The surface's current equilibrium pressure, Pa (bilinear).
    pub surface_stress_pa: f64,
}

impl Patch {
    /// Height, slopes and soil properties at world (x, y), bilinear in the four surrounding
    /// nodes; `None` outside the patch.
    pub fn road(&self, x: f64, y: f64) -> Option<RoadSample> {
        let h = &self.header;
        let (nx, ny) = (h.nx as usize, h.ny as usize);
        if nx == 0 || ny == 0 || self.nodes.len() != nx * ny {
            return None;
        }
        let gu = (x - h.origin_m[0]) / h.spacing_m;
        let gv = (y - h.origin_m[1]) / h.spacing_m;
        let eps = 1e-9;
        if gu < -eps || gv < -eps || gu > (nx - 1) as f64 + eps || gv > (ny - 1) as f64 + eps {
            return None;
        }
        let axis = |g: f64, n: usize| -> (usize, usize, f64) {
            if n == 1 {
                return (0, 0, 0.0);
            }
            let g = g.clamp(0.0, (n - 1) as f64);
            let i0 = (g.floor() as usize).min(n - 2);
            (i0, i0 + 1, g - i0 as f64)
        };
        let (i0, i1, wx) = axis(gu, nx);
        let (j0, j1, wy) = axis(gv, ny);
        let node = |i: usize, j: usize| &self.nodes[j * nx + i];
        let (a, b, c, d) = (node(i0, j0), node(i1, j0), node(i0, j1), node(i1, j1));
        let mix = |f: &dyn Fn(&PatchNode) -> f32| {
            f(a) as f64 * (1.0 - wx) * (1.0 - wy)
                + f(b) as f64 * wx * (1.0 - wy)
                + f(c) as f64 * (1.0 - wx) * wy
                + f(d) as f64 * wx * wy
        };
        let s = h.spacing_m;
        let dzdx = if nx > 1 {
            ((b.height_m - a.height_m) as f64 * (1.0 - wy) + (d.height_m - c.height_m) as f64 * wy) / s
        } else {
            0.0
        };
        let dzdy = if ny > 1 {
            ((c.height_m - a.height_m) as f64 * (1.0 - wx) + (d.height_m - b.height_m) as f64 * wx) / s
        } else {
            0.0
        };
        let nearest = node(if wx < 0.5 { i0 } else { i1 }, if wy < 0.5 { j0 } else { j1 });
        Some(RoadSample {
            height_m: h.height_datum_m + mix(&|n| n.height_m),
            dzdx,
            dzdy,
            stiffness_pa_m: mix(&|n| n.stiffness_pa_m),
            damping_pa_s_m: mix(&|n| n.damping_pa_s_m),
            cohesion_pa: mix(&|n| n.cohesion_pa),
            friction_angle_rad: mix(&|n| n.friction_angle_rad),
            shear_modulus_k_m: mix(&|n| n.shear_modulus_k_m),
            uscs: nearest.uscs,
            surface_stress_pa: mix(&|n| n.surface_stress_pa),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vti_protocol::PROTOCOL_VERSION;

    fn plane_patch() -> Patch {
        // z = 0.1 x − 0.2 y around datum 1.0, nodes at 0.1 m, with stiffness growing in x.
        let header = PatchHeader {
            version: PROTOCOL_VERSION,
            wheel_id: 0,
            tick: 3,
            origin_m: [2.0, 3.0],
            height_datum_m: 1.0,
            spacing_m: 0.1,
            nx: 4,
            ny: 3,
            ..Default::default()
        };
        let mut nodes = Vec::new();
        for j in 0..3 {
            for i in 0..4 {
                let (x, y) = (i as f32 * 0.1, j as f32 * 0.1);
                nodes.push(PatchNode {
                    height_m: 0.1 * x - 0.2 * y,
                    stiffness_pa_m: 1e6 * (1.0 + i as f32),
                    uscs: 10,
                    ..Default::default()
                });
            }
        }
        Patch { header, nodes }
    }

    #[test]
    fn road_query_is_bilinear_and_exact_on_a_plane() {
        let p = plane_patch();
        let r = p.road(2.15, 3.05).unwrap();
        assert!((r.height_m - (1.0 + 0.1 * 0.15 - 0.2 * 0.05)).abs() < 1e-6);
        assert!((r.dzdx - 0.1).abs() < 1e-5 && (r.dzdy + 0.2).abs() < 1e-5);
        assert!((r.stiffness_pa_m - 2.5e6).abs() < 1.0);
        assert_eq!(r.uscs, 10);
        assert!(p.road(1.9, 3.0).is_none());
        assert!(p.road(2.31, 3.0).is_none());
        assert!(p.road(2.3, 3.2).is_some(), "the far corner is inside");
    }
}
