//! Property tests of the compaction law over random load histories (proptest): what must hold
//! for every soil state and every driver stress, not only for the worked examples.
//! - mass: an element keeps its dry mass, ρ·h = m, whatever it is loaded with;
//! - monotone sinkage: a larger stress never leaves a less dense element;
//! - memory: unloading never compacts, and reloading to the previous peak never goes past
//!   the density that peak gave;
//! - heading invariance: a traction turned by any angle gives the field turned, at a point and
//!   over a cell.

use proptest::prelude::*;
use vti_soil::{advance, Drive, ElementState, SoilModel, SoilParams};

const H: f64 = 0.0254;

fn soil() -> SoilModel {
    SoilModel::new(&SoilParams { viscous_time_s: 0.0, ..SoilParams::paper_cl() }).unwrap()
}

fn step(m: &SoilModel, s: ElementState, sigma: f64) -> ElementState {
    let mass = (ElementState::undisturbed(m, H).rho_kg_m3 as f64 * H) as f32;
    advance(m, s, mass, Drive { sigma_pa: sigma, shear_ratio: 0.0 }, 0.05, H * H).state
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn dry_mass_is_kept_through_any_load_history(history in prop::collection::vec(0.0f64..600e3, 1..40)) {
        let m = soil();
        let s0 = ElementState::undisturbed(&m, H);
        let mass = s0.rho_kg_m3 as f64 * s0.thickness_m as f64;
        let mut s = s0;
        for sigma in history {
            s = step(&m, s, sigma);
            let rel = (s.rho_kg_m3 as f64 * s.thickness_m as f64 - mass).abs() / mass;
            prop_assert!(rel < 1e-6, "ρh drifted by {rel:e} at σ = {sigma}");
        }
    }

    #[test]
    fn a_larger_stress_never_leaves_a_looser_element(a in 0.0f64..600e3, b in 0.0f64..600e3) {
        let m = soil();
        let s0 = ElementState::undisturbed(&m, H);
        let (lo, hi) = if a <= b { (a, b) } else { (b, a) };
        let (d_lo, d_hi) = (step(&m, s0, lo).rho_kg_m3, step(&m, s0, hi).rho_kg_m3);
        prop_assert!(d_hi >= d_lo, "σ {hi} gave {d_hi} kg/m³, σ {lo} gave {d_lo}");
    }

    #[test]
    fn unloading_never_compacts_and_reloading_to_the_peak_adds_no_plastic_density(
        peak in 80e3f64..600e3, fraction in 0.0f64..1.0,
    ) {
        let m = soil();
        let loaded = step(&m, ElementState::undisturbed(&m, H), peak);
        let unloaded = step(&m, loaded, peak * fraction);
        prop_assert!(unloaded.rho_kg_m3 <= loaded.rho_kg_m3);
        prop_assert!(unloaded.rho_plastic_kg_m3 == loaded.rho_plastic_kg_m3, "unloading changed the plastic state");
        let reloaded = step(&m, unloaded, peak);
        prop_assert!((reloaded.rho_plastic_kg_m3 - loaded.rho_plastic_kg_m3).abs() <= 1e-3 * loaded.rho_plastic_kg_m3,
            "reloading to the remembered peak is elastic");
    }
}

// Heading invariance (docs/PHYSICS.md §2.5): the tangential kernel of a traction at any heading
// is the x kernel in the traction's own frame, turned; so are the cell integrals; and the
// harmonic assembly the terrain's tables use is exact where the series ends (ν = 5, in the
// unit tests of vti_soil::stress).
proptest! {
    #![proptest_config(ProptestConfig { cases: 128, ..ProptestConfig::default() })]

    #[test]
    fn a_turned_traction_gives_the_turned_field(
        deg in 0.0f64..360.0,
        nu in prop::sample::select(vec![3.0, 3.5, 4.0, 5.0, 6.0]),
        dx in -0.5f64..0.5,
        dy in -0.5f64..0.5,
        z in 0.02f64..0.6,
    ) {
        use vti_soil::stress::{frohlich_tangential, frohlich_tangential_x};
        let t = deg.to_radians();
        let (s, c) = t.sin_cos();
        // The point turned by θ about the load, under the traction turned by θ.
        let got = frohlich_tangential(nu, 1e3, [c, s], c * dx - s * dy, s * dx + c * dy, z);
        let want = frohlich_tangential_x(nu, 1e3, dx, dy, z).turned(t);
        let scale = want.to_array().iter().fold(1e-9f64, |m, v| m.max(v.abs()));
        for (g, w) in got.to_array().iter().zip(want.to_array()) {
            prop_assert!((g - w).abs() <= 1e-9 * scale, "{g} vs {w}");
        }
    }

    #[test]
    fn a_cell_along_a_quarter_turned_heading_is_the_turned_cell(
        deg in 0.0f64..90.0,
        // The cell's centre: whole cells plus at most 0.3, so the field point stays a fifth of a
        // cell or more from every edge line (see below).
        (ni, fu) in (-3i32..=3, -0.3f64..0.3),
        (nj, fv) in (-3i32..=3, -0.3f64..0.3),
        z in 0.2f64..2.0,
    ) {
        let (cu, cv) = (ni as f64 + fu, nj as f64 + fv);
        // A square turned by 90° is the same square: the integral along θ + 90° over the turned
        // cell is the turned integral along θ. Field points within a fifth of a cell of an edge
        // line are not drawn: there the polar quadrature (like the corner one of
        // `CellIntegrator::square`) loses accuracy as the ray length h/cos φ runs up steeply
        // near the corners — 7e-5 at 6 mm inside an edge of a 1 m cell 0.2 m deep, 3e-3 of a
        // small component 5 cm from an edge 1.9 m deep (both found by this test). A terrain's
        // elements sit at column centres, half a cell or more from every edge.
        let ci = vti_soil::CellIntegrator::new(4.0);
        let t = deg.to_radians();
        let a = ci.square_along(cu, cv, 1.0, z, [t.cos(), t.sin()]);
        let q = t + std::f64::consts::FRAC_PI_2;
        let b = ci.square_along(-cv, cu, 1.0, z, [q.cos(), q.sin()]);
        let want = a.turned(std::f64::consts::FRAC_PI_2);
        // The two integrals split the cell at different azimuths (the kink turns with the
        // heading), so each carries its own quadrature error; a wrong turn or sign is off by O(1).
        let scale = want.to_array().iter().fold(1e-12f64, |m, v| m.max(v.abs()));
        for (g, w) in b.to_array().iter().zip(want.to_array()) {
            prop_assert!((g - w).abs() <= 1e-5 * scale, "{g} vs {w}");
        }
    }
}

#[test]
fn the_quarter_turn_case_ci_found() {
    let ci = vti_soil::CellIntegrator::new(4.0);
    let (deg, cu, cv, z) = (53.18945404909427f64, -0.40621146134955805, 0.3758179463164984, 0.6731200506899382);
    let t = deg.to_radians();
    let q = t + std::f64::consts::FRAC_PI_2;
    let a = ci.square_along(cu, cv, 1.0, z, [t.cos(), t.sin()]).turned(std::f64::consts::FRAC_PI_2);
    let b = ci.square_along(-cv, cu, 1.0, z, [q.cos(), q.sin()]);
    let scale = a.to_array().iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for (g, w) in b.to_array().iter().zip(a.to_array()) {
        assert!((g - w).abs() <= 1e-7 * scale, "{g} vs {w}");
    }
}
