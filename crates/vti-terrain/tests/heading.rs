//! The same soil at any heading (docs/PHYSICS.md §2.5): W1's load pattern — a square patch of
//! parabolic pressure with a traction of 30 % of it — turned by 30°, 45° and 90°. The step's
//! stress (direct sum and FFT) is compared with the exact sum along each traction's own heading
//! (`CpuBackend::stress_at`), and the x/y split the terrain used before is shown to fail it.

use vti_ground::TerrainConfig;
use vti_soil::Stress;
use vti_terrain::cpu::{column_stress, Region};
use vti_terrain::fft::FftStress;
use vti_terrain::{ContactForce, CpuBackend, SoilBackend};

const S: f64 = 0.0254;
/// The patch's centre: a column centre, so a quarter turn maps columns onto columns.
const C: f64 = 20.5 * S;
const LAYERS: [usize; 4] = [0, 2, 5, 9];

fn config(heading_harmonics: usize) -> TerrainConfig {
    TerrainConfig { columns: [41, 41], layers: 10, heading_harmonics, ..Default::default() }
}

/// W1's pattern at a 12 × 12 in patch: 24 × 24 contacts, pressure 200 kPa·(1 − (2x/L)²)(1 − (2y/L)²)
/// and a traction of 30 % of it toward −x, all turned by `deg` about the patch's centre.
fn turned_patch(deg: f64) -> Vec<ContactForce> {
    let (sn, cs) = deg.to_radians().sin_cos();
    let (n, half) = (24, 6.0 * S);
    let area = (2.0 * half / n as f64).powi(2);
    let mut out = Vec::new();
    for a in 0..n {
        for b in 0..n {
            let (u, v) = (-half + (a as f64 + 0.5) * 2.0 * half / n as f64, -half + (b as f64 + 0.5) * 2.0 * half / n as f64);
            let p = 200e3 * (1.0 - (u / half).powi(2)) * (1.0 - (v / half).powi(2));
            let (fz, fx) = (p * area, -0.3 * p * area);
            out.push(ContactForce {
                position_m: [C + cs * u - sn * v, C + sn * u + cs * v, 0.0],
                force_n: [cs * fx, sn * fx, -fz],
            });
        }
    }
    out
}

/// σ turned by `deg`: R σ Rᵀ.
fn turn(s: Stress, deg: f64) -> Stress {
    s.turned(deg.to_radians())
}

/// The sample columns: every other column within 10 of the centre.
fn columns() -> Vec<(usize, usize)> {
    (10..=30).step_by(2).flat_map(|i| (10..=30).step_by(2).map(move |j| (i, j))).collect()
}

/// Relative L2 errors (σ_z, whole tensor) of `got` against `exact`.
fn l2(got: &[Stress], exact: &[Stress]) -> (f64, f64) {
    let (mut ez, mut nz, mut et, mut nt) = (0.0, 0.0, 0.0, 0.0);
    for (g, e) in got.iter().zip(exact) {
        ez += (g.zz - e.zz).powi(2);
        nz += e.zz * e.zz;
        for (a, b) in g.to_array().iter().zip(e.to_array()) {
            et += (a - b).powi(2);
            nt += b * b;
        }
    }
    ((ez / nz).sqrt(), (et / nt).sqrt())
}

/// The step's stress at the sample elements by the direct sum and by FFT, and the exact sum.
fn fields(h: usize, deg: f64) -> (Vec<Stress>, Vec<Stress>, Vec<Stress>) {
    let mut b = CpuBackend::new(vti_ground::terrain(config(h)).unwrap(), Some(2)).unwrap();
    b.step(&turned_patch(deg), 0.05).unwrap();
    let t = b.terrain().clone();
    let cells = b.loaded_cells().to_vec();
    let region = Region { i0: 0, i1: 40, j0: 0, j1: 40 };
    let mut fft = FftStress::default();
    assert!(fft.prepare(t.tables(), &cells, region, &[0, 1, 2, 3, 4, 5]));
    let mut planes = vec![0.0f32; 41 * 41 * 10 * 6];
    fft.layers(&mut planes);
    let (mut direct, mut fast, mut exact) = (Vec::new(), Vec::new(), Vec::new());
    let mut col = vec![[0.0; 6]; 10];
    for (i, j) in columns() {
        column_stress(t.tables(), &cells, i, j, &mut col);
        for k in LAYERS {
            direct.push(Stress::from_array(col[k]));
            let e = (k * 41 * 41 + j * 41 + i) * 6;
            fast.push(Stress::from_array(std::array::from_fn(|c| planes[e + c] as f64)));
            let (x, y) = ((i as f64 + 0.5) * S, (j as f64 + 0.5) * S);
            exact.push(b.stress_at(x, y, t.layer_depth(k)).unwrap());
        }
    }
    (direct, fast, exact)
}

#[test]
fn a_turned_load_pattern_matches_the_exact_sum_at_every_heading() {
    for deg in [0.0, 30.0, 45.0, 90.0] {
        let (direct, fast, exact) = fields(4, deg);
        let (dz, dt) = l2(&direct, &exact);
        let (fz, ft) = l2(&fast, &exact);
        eprintln!("{deg}°: direct L2 σ_z {dz:.2e} tensor {dt:.2e}; fft {fz:.2e} {ft:.2e}");
        // On the axes the tables' x kernel is exact (f32 tables); between them four harmonics.
        let tol = if deg % 90.0 == 0.0 { 1e-5 } else { 5e-3 };
        for (what, e) in [("direct σ_z", dz), ("direct tensor", dt), ("fft σ_z", fz), ("fft tensor", ft)] {
            assert!(e < tol, "{deg}°: {what} off the exact sum by {e:.3e} (allowed {tol:.0e})");
        }
    }
    // The x/y split (H = 1), as the terrain stepped before: exact on the axes, wrong between.
    let (direct, _, exact) = fields(1, 45.0);
    let (dz, dt) = l2(&direct, &exact);
    eprintln!("45°, x/y split: direct L2 σ_z {dz:.2e} tensor {dt:.2e}");
    assert!(dt > 2e-2, "the split at 45° should be visibly off: {dt:.3e}");
}

#[test]
fn a_quarter_turn_turns_the_field() {
    // The patch's centre is a column centre, so the turned pattern lands on the turned cells:
    // the stress at (i, j) under the turned load is the turned stress at the column it came
    // from, (j, 40 − i) — to the f32 tables.
    let (base, ..) = fields(4, 0.0);
    let (quarter, ..) = fields(4, 90.0);
    let index: Vec<(usize, usize)> = columns();
    let mut worst = 0.0f64;
    let scale = base.iter().fold(0.0f64, |m, s| m.max(s.zz.abs()));
    for (n, &(i, j)) in index.iter().enumerate() {
        let from = index.iter().position(|&c| c == (j, 40 - i)).unwrap();
        for (m, _) in LAYERS.iter().enumerate() {
            let want = turn(base[from * LAYERS.len() + m], 90.0).to_array();
            let got = quarter[n * LAYERS.len() + m].to_array();
            for (g, w) in got.iter().zip(want) {
                worst = worst.max((g - w).abs() / scale);
            }
        }
    }
    assert!(worst < 1e-6, "a quarter turn off by {worst:.2e} of the peak σ_z");
}

#[test]
fn the_exact_sum_is_the_same_field_turned_at_depth() {
    // At 30° and 45° the turned patch lands on the grid differently, so only the exact sum,
    // which takes any point, can be compared: σ at depth under the turned load at the turned
    // points equals the turned σ of the unturned load, up to how the patch is spread onto
    // cells (a few per mille at 5.5 in and deeper).
    let cfg = config(4);
    let at = |deg: f64| {
        let mut b = CpuBackend::new(vti_ground::terrain(cfg.clone()).unwrap(), Some(2)).unwrap();
        b.step(&turned_patch(deg), 0.05).unwrap();
        b
    };
    let (b0, points) = (at(0.0), [(0.0, 0.0), (0.1, 0.0), (-0.12, 0.05), (0.04, -0.15), (0.2, 0.2)]);
    for deg in [30.0f64, 45.0] {
        let b = at(deg);
        let (sn, cs) = deg.to_radians().sin_cos();
        let (mut err, mut norm) = (0.0, 0.0);
        for &(u, v) in &points {
            for k in [5usize, 9] {
                let z = b.terrain().layer_depth(k);
                let want = turn(b0.stress_at(C + u, C + v, z).unwrap(), deg);
                let got = b.stress_at(C + cs * u - sn * v, C + sn * u + cs * v, z).unwrap();
                for (g, w) in got.to_array().iter().zip(want.to_array()) {
                    err += (g - w).powi(2);
                    norm += w * w;
                }
            }
        }
        let e = (err / norm).sqrt();
        eprintln!("{deg}°: exact sum turned vs unturned, L2 {e:.2e}");
        assert!(e < 1e-2, "{deg}°: the turned field differs by {e:.3e}");
    }
}
