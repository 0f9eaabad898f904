//! Conversions between the terrain's types and the wire's, shared by the daemon and the
//! in-process runner of `vti run` (the two must agree bit for bit).

use vti_protocol::{PatchHeader, PatchNode, SoilEnergy, WheelState, MAX_PATCH_NODES, PROTOCOL_VERSION};
use vti_terrain::{PatchRequest, StepReport};

/// The patch the daemon cuts for a wheel state: ±(radius + margin) along x, ±(width/2 +
/// margin) along y, footprint half-size width/2, shrunk to [`MAX_PATCH_NODES`].
pub fn patch_request(s: &WheelState, margin_m: f64, spacing_m: f64) -> PatchRequest {
    let req = PatchRequest {
        center_m: [s.position_m[0], s.position_m[1]],
        half_extent_m: [s.radius_m + margin_m, 0.5 * s.width_m + margin_m],
        footprint_half_size_m: 0.5 * s.width_m,
    };
    fit_patch(req, spacing_m)
}

/// Shrinks a patch request so it stays within [`MAX_PATCH_NODES`].
fn fit_patch(mut req: PatchRequest, spacing: f64) -> PatchRequest {
    let nodes = |r: &PatchRequest| {
        ((2.0 * r.half_extent_m[0] / spacing).floor() + 1.0) * ((2.0 * r.half_extent_m[1] / spacing).floor() + 1.0)
    };
    while nodes(&req) > MAX_PATCH_NODES as f64 {
        req.half_extent_m[0] *= 0.9;
        req.half_extent_m[1] *= 0.9;
    }
    req
}

/// A terrain patch's header as the wire carries it: the `tick` of the state it answers, the
/// newest tick of the wheel whose contacts the surface includes, and the surface's soil step
/// (the patch's own `tick`: soil steps done).
#[inline]
pub fn wire_header(wheel_id: u32, tick: u64, contacts_tick: u64, p: &vti_terrain::Patch) -> PatchHeader {
    PatchHeader {
        version: PROTOCOL_VERSION,
        wheel_id,
        tick,
        origin_m: p.origin_m,
        height_datum_m: p.height_datum_m,
        spacing_m: p.spacing_m,
        nx: p.size[0] as u32,
        ny: p.size[1] as u32,
        soil_step: p.tick,
        contacts_tick,
    }
}

/// A terrain patch node as the wire carries it.
#[inline]
pub fn wire_node(q: &vti_terrain::PatchNode) -> PatchNode {
    PatchNode {
        height_m: q.height_m,
        normal: q.normal,
        stiffness_pa_m: q.stiffness_pa_m,
        damping_pa_s_m: q.damping_pa_s_m,
        cohesion_pa: q.cohesion_pa,
        friction_angle_rad: q.friction_angle_rad,
        shear_modulus_k_m: q.shear_modulus_k_m,
        uscs: q.uscs,
        _pad: [0; 3],
        surface_stress_pa: q.surface_stress_pa,
    }
}

/// The energy message of one wheel (its `share` of the step, by load) or of the total
/// (`share` 1, `wheel_id` = [`vti_protocol::TOTAL_WHEEL_ID`]) for the step `report` of `tick`.
#[inline]
pub fn energy_message(wheel_id: u32, tick: u64, report: &StepReport, share: f64) -> SoilEnergy {
    SoilEnergy {
        version: PROTOCOL_VERSION,
        wheel_id,
        tick,
        energy_step_j: report.energy_step_j * share,
        energy_total_j: report.energy_total_j,
        power_w: report.power_w * share,
        peak_sinkage_m: report.peak_sinkage_m,
        soil_step: report.tick,
    }
}

/// Each wheel's share of a step's energy: its load over the total load (all zero when no
/// wheel carried load). The shares of loaded wheels sum to 1.
pub fn load_shares<const N: usize>(loads_n: &[f64; N]) -> [f64; N] {
    let total: f64 = loads_n.iter().sum();
    loads_n.map(|l| if total > 0.0 { l / total } else { 0.0 })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn patches_are_shrunk_to_the_node_limit_and_small_ones_kept() {
        let s = WheelState { position_m: [1.0, 2.0, 0.5], radius_m: 0.5, width_m: 0.3, ..Default::default() };
        let small = patch_request(&s, 0.1, 0.05);
        assert_eq!(small.half_extent_m, [0.6, 0.25]);
        assert_eq!(small.center_m, [1.0, 2.0]);
        let big = patch_request(&WheelState { radius_m: 5.0, width_m: 5.0, ..s }, 0.1, 0.01);
        let n = ((2.0 * big.half_extent_m[0] / 0.01).floor() + 1.0) * ((2.0 * big.half_extent_m[1] / 0.01).floor() + 1.0);
        assert!(n <= MAX_PATCH_NODES as f64 && n > 0.6 * MAX_PATCH_NODES as f64, "{n} nodes");
    }

    #[test]
    fn load_shares_sum_to_one_and_follow_the_loads() {
        let s = load_shares(&[1.0, 3.0, 0.0, 4.0]);
        assert_eq!(s, [0.125, 0.375, 0.0, 0.5]);
        assert_eq!(load_shares(&[0.0; 3]), [0.0; 3]);
        let report = StepReport { energy_step_j: 8.0, power_w: 160.0, energy_total_j: 20.0, ..Default::default() };
        let parts: f64 = s.iter().map(|&x| energy_message(0, 1, &report, x).energy_step_j).sum();
        assert_eq!(parts, 8.0);
    }
}
