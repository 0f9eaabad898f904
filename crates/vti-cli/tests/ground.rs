//! `vti ground` on the road-on-landscape example: what it prints is the terrain the config
//! builds (extent, the exact height range, the road), and the picture is a PNG of the stated
//! size whose pixels show relief; a tiled world is refused by name.

use std::path::PathBuf;
use std::process::Command;

fn config(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../config").join(name)
}

#[test]
fn the_ground_picture_shows_the_terrain_the_config_builds() {
    let dir = std::env::temp_dir().join(format!("vti-ground-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let png = dir.join("ground.png");
    let out = Command::new(env!("CARGO_BIN_EXE_vti"))
        .args(["ground", "--config"])
        .arg(config("road-on-landscape.toml"))
        .arg("--out")
        .arg(&png)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    // The terrain as the config builds it.
    let cfg = vti_server::ServerConfig::load(&config("road-on-landscape.toml")).unwrap();
    let t = vti_ground::terrain(cfg.terrain).unwrap();
    let z = &t.columns.undisturbed_m;
    let (lo, hi) = z.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
    assert!(text.contains("120 × 120 columns of 0.05 m, x 5.000 … 11.000 m, y 3.500 … 9.500 m"), "{text}");
    assert!(text.contains(&format!("undisturbed height {lo:.4} … {hi:.4} m")), "{text}");
    assert!(text.contains("road 0: ") && text.contains("sample-curved-road.crg"), "{text}");
    // A PNG: the signature, then IHDR's width and height (big-endian).
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    let dim = |at: usize| u32::from_be_bytes(bytes[at..at + 4].try_into().unwrap());
    assert_eq!((dim(16), dim(20)), (910, 800), "720 px along the longer side, plus axes and the colour bar");
    // Relief drawn: the shaded map compresses far worse than the flat default ground's.
    let flat = dir.join("flat.png");
    assert!(Command::new(env!("CARGO_BIN_EXE_vti")).args(["ground", "--out"]).arg(&flat).status().unwrap().success());
    let flat_len = std::fs::metadata(&flat).unwrap().len() as usize;
    assert!(bytes.len() * 10 > 14 * flat_len, "{} bytes against the flat ground's {flat_len}", bytes.len());
    let tiled = Command::new(env!("CARGO_BIN_EXE_vti"))
        .args(["ground", "--config"])
        .arg(config("tiled-example.toml"))
        .arg("--out")
        .arg(dir.join("tiled.png"))
        .output()
        .unwrap();
    assert!(!tiled.status.success());
    assert!(
        String::from_utf8_lossy(&tiled.stderr).contains("draws untiled terrains"),
        "{}",
        String::from_utf8_lossy(&tiled.stderr)
    );
    let _ = std::fs::remove_dir_all(&dir);
}
