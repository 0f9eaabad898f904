//! `vti risk` on config/risk-example.toml: the stress it reports under the tyre's centre starts
//! at the Keller footprint's contact stress, density never falls from pass to pass, the second
//! identical pass compacts less than the first, the heavier tyre compacts deeper, nothing
//! compacts where the stress stays well below the precompression stress; bad tyres are named.

use std::path::PathBuf;
use std::process::Command;
use vti_soil::contact::{Footprint, Tyre};

fn example() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../config/risk-example.toml")
}

#[test]
fn the_risk_report_follows_the_passes() {
    let out = std::env::temp_dir().join(format!("vti-risk-{}", std::process::id()));
    let run =
        Command::new(env!("CARGO_BIN_EXE_vti")).args(["risk", "--input"]).arg(example()).arg("--out").arg(&out).output().unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let csv = std::fs::read_to_string(out.join("risk.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header.len(), 4 + 3 * 4, "three passes (front, rear twice): {header:?}");
    let rows: Vec<Vec<f64>> =
        lines.map(|l| l.split(',').enumerate().filter(|(k, _)| *k != 1).map(|(_, v)| v.parse().unwrap()).collect()).collect();
    assert_eq!(rows.len(), 32, "0.8 m in layers of 0.025 m");
    // Columns after dropping the soil name: depth, ρ0, σ_pc0, then per pass σ_z, driver, ρ, σ_pc.
    let col = |pass: usize, what: usize| 3 + 4 * pass + what;
    // Under the centre, 1.25 cm down, σ_z is the contact stress there (the footprint's own, a
    // little smoothed by the 2.5 cm cells and the depth: its peak along x is a near-cusp).
    let front = Footprint::keller_2005(&Tyre {
        load_kn: 25.0,
        width_m: 0.54,
        diameter_m: 1.45,
        inflation_kpa: 110.0,
        recommended_kpa: 90.0,
    })
    .unwrap();
    let contact = front.stress_kpa(0.0, 0.0);
    assert!(
        (rows[0][col(0, 0)] / contact - 1.0).abs() < 0.1,
        "σ_z {} kPa at the top vs the contact stress {contact}",
        rows[0][col(0, 0)]
    );
    let mut gained = [0.0f64; 3];
    for r in &rows {
        let mut before = r[1];
        for (p, g) in gained.iter_mut().enumerate() {
            let rho = r[col(p, 2)];
            assert!(rho >= before, "density fell at {} m in pass {p}: {before} → {rho}", r[0]);
            *g += rho - before;
            before = rho;
        }
        // Well below the precompression stress nothing compacts (shear lowers the yield a little).
        if (0..3).all(|p| r[col(p, 1)] < 0.8 * r[2]) {
            assert_eq!(r[col(2, 2)], r[1], "{} m compacted below its precompression stress", r[0]);
        }
    }
    assert!(gained[2] < gained[1], "the second identical pass compacts less: {gained:?}");
    let depth = |p: usize| rows.iter().filter(|r| r[col(p, 2)] > r[1] * 1.001).map(|r| r[0]).fold(0.0, f64::max);
    assert!(
        depth(1) > depth(0) && depth(0) > 0.1,
        "the 40 kN rear tyre compacts deeper than the 25 kN front: {} vs {} m",
        depth(1),
        depth(0)
    );
    let text = String::from_utf8(run.stdout).unwrap();
    assert!(text.contains(&format!("compacted to {:.3} m deep", depth(2) + 0.0125)), "{text}");
    assert!(std::fs::metadata(out.join("risk.png")).unwrap().len() > 20_000);
    // A tyre outside the model is named.
    let bad = out.join("bad.toml");
    std::fs::write(&bad, std::fs::read_to_string(example()).unwrap().replace("width_m = 0.54", "width_m = 5.4")).unwrap();
    let run =
        Command::new(env!("CARGO_BIN_EXE_vti")).args(["risk", "--input"]).arg(&bad).arg("--out").arg(&out).output().unwrap();
    let e = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success() && e.contains("tyre `front 540/65R28`") && e.contains("width_m"), "{e}");
    let _ = std::fs::remove_dir_all(&out);
}

/// The profile of config/risk-suction-example.toml at a matric suction: the deepest layer
/// whose density rose by more than 0.1 %, and the density gained over the profile (Mg/m³·layers).
fn compaction_at_suction(kpa: f64) -> (f64, f64) {
    let out = std::env::temp_dir().join(format!("vti-risk-suction-{}-{kpa}", std::process::id()));
    std::fs::create_dir_all(&out).unwrap();
    let input = out.join("in.toml");
    let text = std::fs::read_to_string(example().with_file_name("risk-suction-example.toml")).unwrap();
    assert_eq!(text.matches("matric_suction_kpa = 10.0").count(), 2);
    std::fs::write(&input, text.replace("matric_suction_kpa = 10.0", &format!("matric_suction_kpa = {kpa:.1}"))).unwrap();
    let run =
        Command::new(env!("CARGO_BIN_EXE_vti")).args(["risk", "--input"]).arg(&input).arg("--out").arg(&out).output().unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let csv = std::fs::read_to_string(out.join("risk.csv")).unwrap();
    let rows: Vec<Vec<f64>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').enumerate().filter(|(k, _)| *k != 1).map(|(_, v)| v.parse().unwrap()).collect())
        .collect();
    let last = rows[0].len() - 2; // the last pass's density
    let depth = rows.iter().filter(|r| r[last] > r[1] * 1.001).map(|r| r[0]).fold(0.0, f64::max);
    let gained = rows.iter().map(|r| r[last] - r[1]).sum();
    let _ = std::fs::remove_dir_all(&out);
    (depth, gained)
}

#[test]
fn a_wetter_soil_compacts_deeper() {
    // de Lima et al. 2020: at lower suction N and λ fall, so the same bulk density sits nearer
    // the virgin line (a lower precompression stress) and the same tyres compact more.
    let (wet, dry) = (compaction_at_suction(10.0), compaction_at_suction(300.0));
    assert!(wet.0 > 0.05 && wet.0 > dry.0, "compacted depth wet {} m vs dry {} m", wet.0, dry.0);
    assert!(wet.1 > dry.1, "density gained wet {} vs dry {}", wet.1, dry.1);
}
