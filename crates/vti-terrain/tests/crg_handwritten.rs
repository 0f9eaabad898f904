//! OpenCRG files written by hand, as the field's tools and the ASAM samples write them, each
//! read by VTI and by the OpenCRG C library (pycrg, tests/data/pycrg_eval.py): the same u and v
//! ranges and the same z(u, v) and x, y(u, v) at 147 points each. One file per header feature:
//! inline `!` comments on block, format, channel and key lines, a `U:` line, ISO-8859-1 text,
//! a start and end z without a slope channel, a start slope, and a header with no $ROAD_CRG
//! block at all (every key at the C library's default).
//!
//! Needs python3 with pycrg (scripts/test.sh installs it); skips without it unless
//! VTI_REQUIRE_TOOLS=1.

use std::path::{Path, PathBuf};
use std::process::Command;
use vti_terrain::crg::read_crg;

const DOLLARS: &str = "$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$";

/// LRFI records: 5 cross sections of 3 long sections, 10 characters a value.
fn lrfi_rows() -> String {
    (0..5)
        .map(|i| {
            (0..3)
                .map(|j| format!("{:>10.4}", 0.1 * i as f64 + 0.05 * (j * j) as f64 - 0.02 * (i * j) as f64))
                .collect::<String>()
                + "\n"
        })
        .collect()
}

fn files() -> Vec<(&'static str, Vec<u8>)> {
    let three = "D:long section 1,m   ! right\nD:long section 2,m\nD:long section 3,m ! left\n";
    let comments = format!(
        "* written by hand\n$CT   ! comment block\nA road with comments everywhere\n$\n$ROAD_CRG   ! crg road parameters\nreference_line_start_u   = 2.0   ! m\nreference_line_increment = 1.0   ! m\nlong_section_v_right = -1.0 ! m\nlong_section_v_increment = 1.0\n$\n$KD_DEFINITION   ! definitions\n#:LRFI   ! text, 10 characters\nU:reference line u,m,0,1.0  ! virtual channel\n{three}$\n{DOLLARS}\n{}",
        lrfi_rows()
    );
    let mut latin1 = comments.replace("A road with comments everywhere", "Stra\u{e9}e \u{fc}ber den Berg").into_bytes();
    // The header's non-ASCII text in ISO-8859-1: é = 0xE9, ü = 0xFC (one byte each).
    let text = String::from_utf8(latin1.clone()).unwrap();
    latin1 = text.chars().map(|c| c as u32 as u8).collect();
    let end_z = format!(
        "$ROAD_CRG\nreference_line_increment = 1.0\nlong_section_v_right = -1.0\nlong_section_v_increment = 1.0\nreference_line_start_z = 0.5\nreference_line_end_z = 1.5\n$\n$KD_DEFINITION\n#:LRFI\n{three}$\n{DOLLARS}\n{}",
        lrfi_rows()
    );
    let start_slope = end_z.replace("reference_line_end_z = 1.5", "reference_line_start_s = 0.05");
    let minimal = format!(
        "$KD_DEFINITION\n#:LDFI\nD:long section at v = -0.004,m\nD:long section at v = 0.006,m\n$\n{DOLLARS}\n{}",
        (0..6).map(|i| format!("{:>20.10e}{:>20.10e}\n", 0.001 * i as f64, -0.002 * i as f64 + 0.01)).collect::<String>()
    );
    vec![
        ("comments.crg", comments.into_bytes()),
        ("latin1.crg", latin1),
        ("end_z.crg", end_z.into_bytes()),
        ("start_slope.crg", start_slope.into_bytes()),
        ("minimal.crg", minimal.into_bytes()),
    ]
}

#[test]
fn hand_written_headers_read_as_the_opencrg_library_reads_them() {
    let ok = Command::new("python3").args(["-c", "import pycrg"]).output().map(|o| o.status.success()).unwrap_or(false);
    if !ok {
        assert!(std::env::var("VTI_REQUIRE_TOOLS").as_deref() != Ok("1"), "VTI_REQUIRE_TOOLS=1 but python3 lacks pycrg");
        eprintln!("SKIP: python3 with pycrg not found (scripts/test.sh installs it)");
        return;
    }
    let dir: PathBuf = std::env::temp_dir().join(format!("vti-crg-hand-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let paths: Vec<PathBuf> = files()
        .into_iter()
        .map(|(name, bytes)| {
            let p = dir.join(name);
            std::fs::write(&p, bytes).unwrap();
            p
        })
        .collect();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/pycrg_eval.py");
    let out = Command::new("python3").arg(&script).args(&paths).output().expect("python3 runs");
    assert!(out.status.success(), "pycrg failed: {}", String::from_utf8_lossy(&out.stderr));
    for path in &paths {
        let name = path.file_name().unwrap().to_string_lossy();
        let road = read_crg(path).unwrap_or_else(|e| panic!("{name}: {e}"));
        let csv = std::fs::read_to_string(format!("{}.csv", path.display())).unwrap();
        let mut lines = csv.lines();
        let range: Vec<f64> = lines.next().unwrap().split(',').skip(1).map(|t| t.parse().unwrap()).collect();
        let (u1, v0, v1) = (road.u0_m + (road.nu() - 1) as f64 * road.du_m, road.v_m[0], road.v_m[road.v_m.len() - 1]);
        for (ours, theirs, what) in
            [(road.u0_m, range[0], "start u"), (u1, range[1], "end u"), (v0, range[2], "right v"), (v1, range[3], "left v")]
        {
            assert!((ours - theirs).abs() < 1e-9, "{name}: {what} {ours} vs the C library's {theirs}");
        }
        let (mut worst_z, mut n) = (0.0f64, 0);
        for l in lines {
            let v: Vec<f64> = l.split(',').skip(1).map(|t| t.parse().unwrap()).collect();
            let (u, w, x, y, z) = (v[0], v[1], v[2], v[3], v[4]);
            let ours = road.uv_to_z(u, w).unwrap_or_else(|| panic!("{name}: no z at ({u}, {w})"));
            worst_z = worst_z.max((ours - z).abs());
            let p = road.uv_to_xy(u, w).unwrap();
            assert!((p[0] - x).hypot(p[1] - y) < 1e-6, "{name}: xy at ({u}, {w}): {p:?} vs ({x}, {y})");
            n += 1;
        }
        assert_eq!(n, 147);
        // The C library keeps elevations in single precision.
        assert!(worst_z < 2e-6, "{name}: z(u, v) differs from the C library's by {worst_z} m");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn any_field_with_a_leading_star_is_nan() {
    let data = "       0.1*missing*       0.3\n**unused**       0.2         *\n       0.1       0.2       0.3\n";
    let text = format!(
        "$ROAD_CRG\nreference_line_increment = 1.0\nlong_section_v_increment = 1.0\n$\n$KD_DEFINITION\n#:LRFI\nD:long section 1,m\nD:long section 2,m\nD:long section 3,m\n$\n{DOLLARS}\n{data}"
    );
    let dir = std::env::temp_dir().join(format!("vti-crg-nan-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("nan.crg");
    std::fs::write(&p, text).unwrap();
    let road = read_crg(&p).unwrap();
    let nan: Vec<bool> = road.z_m.iter().map(|z| z.is_nan()).collect();
    assert_eq!(nan, [false, true, false, true, false, true, false, false, false]);
    let _ = std::fs::remove_dir_all(&dir);
}
