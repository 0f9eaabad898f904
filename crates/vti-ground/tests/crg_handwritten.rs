//! OpenCRG files written by hand, as the field's tools and the ASAM samples write them, each
//! read by VTI and by the OpenCRG C library (pycrg, tests/data/pycrg_eval.py): the same u and v
//! ranges, the same z(u, v) (no data at the same points) and x, y(u, v) at 147 points each. One
//! file per feature: inline `!` comments on block, format, channel and key lines, a `U:` line,
//! ISO-8859-1 text, a start and end z without a slope channel, a start slope, a header with no
//! $ROAD_CRG block at all (every key at the C library's default), the NaN spellings, banking
//! without a channel and clipped at `long_section_v_left`, `$ROAD_CRG_FILE` references (a
//! relative name split over two lines, an environment variable, a referencing file whose own
//! `$ROAD_CRG_MODS` block replaces the referenced file's), the `$ROAD_CRG_MODS` scaling, NaN
//! handling and moves (read by the C library with its modifiers applied), a reference line
//! whose end x/y the integrated headings miss, and a curved, banked, sloped road with holes.
//!
//! Needs python3 with pycrg (scripts/test.sh installs it); skips without it unless
//! VTI_REQUIRE_TOOLS=1.

use std::path::{Path, PathBuf};
use std::process::Command;
use vti_ground::crg::read_crg;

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

/// A text CRG file: `keys` in $ROAD_CRG, the channel definitions, then the records (8 values
/// of 10 characters a line, LRFI).
fn lrfi(keys: &str, defs: &[&str], records: &[Vec<String>], mods: &str) -> String {
    let mut data = String::new();
    for r in records {
        for line in r.chunks(8) {
            data.push_str(&line.concat());
            data.push('\n');
        }
    }
    let defs: String = defs.iter().map(|d| format!("D:{d}\n")).collect();
    format!("$ROAD_CRG\n{keys}$\n{mods}$KD_DEFINITION\n#:LRFI\n{defs}$\n{DOLLARS}\n{data}")
}

/// A curved, sloped, banked road of 12 cross sections 1 m apart and 5 long sections from
/// v = −1.5 to 1.5 m (channels phi, slope, banking, then the sections); `hole` gives the NaN
/// cells (cross section, long section).
fn curved(keys: &str, mods: &str, hole: impl Fn(usize, usize) -> bool) -> String {
    let f = |x: f64| format!("{x:>10.5}");
    let records: Vec<Vec<String>> = (0..12)
        .map(|i| {
            let t = i as f64;
            let mut r = vec![f(0.3 + 0.04 * t), f(0.02 - 0.003 * t), f(0.05 - 0.008 * t)];
            r.extend((0..5).map(|j| {
                if hole(i, j) {
                    "**********".to_string()
                } else {
                    f(0.01 * ((i * 7 + j * 3) % 5) as f64 - 0.02 * j as f64)
                }
            }));
            r
        })
        .collect();
    let defs = [
        "reference line phi,rad",
        "reference line slope,m/m",
        "reference line banking,m/m",
        "long section 1,m",
        "long section 2,m",
        "long section 3,m",
        "long section 4,m",
        "long section 5,m",
    ];
    let keys = format!("reference_line_start_u = 1.0\nreference_line_increment = 1.0\nreference_line_start_x = 3.0\nreference_line_start_y = -2.0\nreference_line_start_phi = 0.3\nreference_line_start_z = 0.4\nlong_section_v_right = -1.5\nlong_section_v_left = 1.5\nlong_section_v_increment = 0.75\n{keys}");
    lrfi(&keys, &defs, &records, mods)
}

/// The files, each with whether the C library reads it with its modifiers applied, and the
/// files they refer to (in `sub/`).
/// A file's name, its bytes, and whether the C library reads it with its modifiers applied.
type File = (&'static str, Vec<u8>, bool);

fn files() -> (Vec<File>, Vec<(&'static str, Vec<u8>)>) {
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
    // A start slope that misses the end z: integrated back from the end and blended.
    let slope_end_z = end_z.replace("reference_line_end_z = 1.5", "reference_line_end_z = 1.5\nreference_line_start_s = 0.05");
    let minimal = format!(
        "$KD_DEFINITION\n#:LDFI\nD:long section at v = -0.004,m\nD:long section at v = 0.006,m\n$\n{DOLLARS}\n{}",
        (0..6).map(|i| format!("{:>20.10e}{:>20.10e}\n", 0.001 * i as f64, -0.002 * i as f64 + 0.01)).collect::<String>()
    );
    // Every NaN spelling the C library knows, and the two it reads as 0.
    let fields = [
        "**unused**",
        "*missing**",
        "       nan",
        "          ",
        "         *",
        "**********",
        "    -0.125",
        "   1.5e-02",
        "  0.25    ",
    ];
    let nan_records: Vec<Vec<String>> = (0..6)
        .map(|i| {
            (0..3)
                .map(|j| {
                    if (2..5).contains(&i) {
                        fields[(i - 2) * 3 + j].to_string()
                    } else {
                        format!("{:>10.4}", 0.01 * (i + j) as f64)
                    }
                })
                .collect()
        })
        .collect();
    let sections = ["long section 1,m", "long section 2,m", "long section 3,m"];
    let nan = lrfi("reference_line_increment = 1.0\nlong_section_v_right = -1.0\nlong_section_v_increment = 1.0\nlong_section_v_left = 1.0\n", &sections, &nan_records, "");
    let flat: Vec<Vec<String>> = (0..5).map(|i| (0..3).map(|j| format!("{:>10.4}", 0.01 * (i * j) as f64)).collect()).collect();
    // Banking from the keys: the start value throughout (the end value is no ramp target),
    // and only up to `long_section_v_left` (absent: 0, so only the right side banks).
    let bank_keys = lrfi("reference_line_increment = 1.0\nlong_section_v_right = -1.0\nlong_section_v_increment = 1.0\nreference_line_start_b = 0.1\nreference_line_end_b = 0.3\n", &sections, &flat, "");
    let bank_channel: Vec<Vec<String>> = (0..5)
        .map(|i| (0..4).map(|j| format!("{:>10.4}", if j == 3 { 0.05 * i as f64 } else { 0.01 * (i + j) as f64 })).collect())
        .collect();
    let bank_v_left = lrfi(
        "reference_line_increment = 1.0\nlong_section_v_right = -1.0\nlong_section_v_increment = 1.0\nlong_section_v_left = 0.5\n",
        &["long section 1,m", "long section 2,m", "long section 3,m", "reference line banking,m/m"],
        &bank_channel,
        "",
    );
    let holes = |i: usize, j: usize| (i == 4 && j == 2) || (i == 7 && j == 0) || (i == 9 && j >= 3);
    let scale = "$ROAD_CRG_MODS ! scaled\nSCALE_Z_GRID = 2\nscale_slope = 0.5\nscale_banking = 1.5\nscale_length = 1.25\nscale_width = 0.8\nscale_curvature = 2.0\n$\n";
    let refpoint = "$ROAD_CRG_MODS\nrefpoint_u_fraction = 0.5\nrefpoint_u_offset = 0.3\nrefpoint_v = 0.25\nrefpoint_x = 100\nrefpoint_y = -50\nrefpoint_z = 3\nrefpoint_phi = 1.0\n$\n";
    let refline = "$ROAD_CRG_MODS\nrefline_offset_x = 5\nrefline_offset_y = -2\nrefline_offset_z = 0.5\nrefline_offset_phi = 0.3\nrefline_rotcenter_x = 1\nrefline_rotcenter_y = 2\n$\n";
    let nan_set = "$ROAD_CRG_MODS\ngrid_nan_mode = 1\ngrid_nan_offset = -0.25\n$\n";
    // The mode as the ASAM sample writes it (`2.000000000+e00`: C's atoi reads 2).
    let nan_last = "$ROAD_CRG_MODS\ngrid_nan_mode = 2.000000000+e00\n$\n";
    let edges = |i: usize, j: usize| holes(i, j) || (i == 2 && j <= 1) || (i == 5 && j == 4);
    // A file referring to another: a relative name split over two lines, and one through an
    // environment variable whose own modifier block replaces the referenced file's.
    let reference =
        "$CT\nrefers to sub/road.crg\n$\n$ROAD_CRG_FILE ! the road\n* a comment line\n  sub/ro   ! split\n  ad.crg\n$\n";
    // End x/y off the integrated line's end by (0.3, −0.4) m: the C library pulls the line
    // onto them.
    let end = (1..12).fold([3.0f64, -2.0], |[x, y], i| {
        let a = 0.3 + 0.04 * i as f64;
        [x + a.cos(), y + a.sin()]
    });
    let end_xy =
        curved(&format!("reference_line_end_x = {}\nreference_line_end_y = {}\n", end[0] + 0.3, end[1] - 0.4), "", |_, _| false);
    let reference_env = format!("$ROAD_CRG_FILE\n  $VTI_CRG_TEST_SUB/road_moved.crg\n$\n{refpoint}");
    (
        vec![
            ("comments.crg", comments.into_bytes(), false),
            ("latin1.crg", latin1, false),
            ("end_z.crg", end_z.into_bytes(), false),
            ("start_slope.crg", start_slope.into_bytes(), false),
            ("minimal.crg", minimal.into_bytes(), false),
            ("nan.crg", nan.into_bytes(), false),
            ("bank_keys.crg", bank_keys.into_bytes(), false),
            ("bank_v_left.crg", bank_v_left.into_bytes(), false),
            ("holes.crg", curved("", "", holes).into_bytes(), false),
            ("end_xy.crg", end_xy.into_bytes(), false),
            ("slope_end_z.crg", slope_end_z.into_bytes(), false),
            // A slope channel whose integral misses the end z by 0.3 m.
            ("channel_end_z.crg", curved("reference_line_end_z = 0.9\n", "", |_, _| false).into_bytes(), false),
            ("mods_scale.crg", curved("", scale, holes).into_bytes(), true),
            ("mods_refpoint.crg", curved("", refpoint, |_, _| false).into_bytes(), true),
            ("mods_refline.crg", curved("", refline, holes).into_bytes(), true),
            ("mods_nan_set.crg", curved("", nan_set, edges).into_bytes(), true),
            ("mods_nan_last.crg", curved("", nan_last, edges).into_bytes(), true),
            // Evaluation options (border modes, search, warnings): no effect on the road itself.
            ("opts.crg", curved("", "$ROAD_CRG_OPTS\nBORDER_MODE_U = 1\nborder_offset_u = 0.5\nborder_mode_v = 0 ! NaN\nrefline_search_far = 2.5\nwarn_msgs = 0\nlog_eval = 20\n$\n", holes).into_bytes(), false),
            ("reference.crg", reference.as_bytes().to_vec(), false),
            ("reference_env.crg", reference_env.into_bytes(), true),
        ],
        vec![
            ("road.crg", curved("", "", holes).into_bytes()),
            ("road_moved.crg", curved("", refline, |_, _| false).into_bytes()),
        ],
    )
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
    let sub = dir.join("sub");
    std::fs::create_dir_all(&sub).unwrap();
    let (main, referenced) = files();
    for (name, bytes) in referenced {
        std::fs::write(sub.join(name), bytes).unwrap();
    }
    // The environment variable a reference names (set before any reader runs; no other test
    // of this binary reads it).
    std::env::set_var("VTI_CRG_TEST_SUB", &sub);
    let mut args: Vec<std::ffi::OsString> = Vec::new();
    let mut paths = Vec::new();
    for modifiers in [false, true] {
        if modifiers {
            args.push("--modifiers".into());
        }
        for (name, bytes, _) in main.iter().filter(|f| f.2 == modifiers) {
            let p = dir.join(name);
            std::fs::write(&p, bytes).unwrap();
            args.push(p.clone().into());
            paths.push(p);
        }
    }
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/pycrg_eval.py");
    // The C library takes a relative reference from its working folder, VTI from the
    // referencing file's: the same file here.
    let out = Command::new("python3").arg(&script).args(&args).current_dir(&dir).output().expect("python3 runs");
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
        let (mut worst_z, mut n, mut no_data) = (0.0f64, 0, 0);
        for l in lines {
            let v: Vec<f64> = l.split(',').skip(1).map(|t| t.parse().unwrap()).collect();
            let (u, w, x, y, z) = (v[0], v[1], v[2], v[3], v[4]);
            match road.uv_to_z(u, w) {
                Some(ours) => worst_z = worst_z.max((ours - z).abs()),
                None => {
                    assert!(z.is_nan(), "{name}: no z at ({u}, {w}), the C library's {z}");
                    no_data += 1;
                }
            }
            let p = road.uv_to_xy(u, w).unwrap();
            assert!((p[0] - x).hypot(p[1] - y) < 1e-6, "{name}: xy at ({u}, {w}): {p:?} vs ({x}, {y})");
            n += 1;
        }
        assert_eq!(n, 147);
        eprintln!("{name}: {n} points, z within {worst_z:.1e} m of the C library's, {no_data} without data in both");
        // The C library keeps elevations in single precision.
        assert!(worst_z < 2e-6, "{name}: z(u, v) differs from the C library's by {worst_z} m");
        // The files with holes have points without data, the filled ones none.
        let holes = ["nan.crg", "holes.crg", "mods_scale.crg", "mods_refline.crg", "reference.crg", "opts.crg"];
        assert_eq!(no_data > 0, holes.contains(&name.as_ref()), "{name}: {no_data} points without data");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn text_fields_read_as_the_c_library_reads_them() {
    // `*…` and letters: NaN; exactly `**unused**` and a blank field: 0.
    let data = "       0.1*missing*       nan\n**unused**       0.2         *\n          -0.125e-1       0.3\n";
    let text = format!(
        "$ROAD_CRG\nreference_line_increment = 1.0\nlong_section_v_increment = 1.0\n$\n$KD_DEFINITION\n#:LRFI\nD:long section 1,m\nD:long section 2,m\nD:long section 3,m\n$\n{DOLLARS}\n{data}"
    );
    let dir = std::env::temp_dir().join(format!("vti-crg-nan-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("nan.crg");
    std::fs::write(&p, &text).unwrap();
    let road = read_crg(&p).unwrap();
    let z: Vec<String> = road.z_m.iter().map(|z| format!("{z}")).collect();
    assert_eq!(z, ["0.1", "NaN", "NaN", "0", "0.2", "NaN", "0", "-0.0125", "0.3"]);
    // A Fortran `D` exponent is refused (C's atof would read `1.5D+02` as 1.5), naming the line.
    std::fs::write(&p, text.replace("       0.3", "   1.5D+02")).unwrap();
    let e = read_crg(&p).unwrap_err().to_string();
    assert!(e.contains("nan.crg:14") && e.contains("`1.5D+02` is not a number"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn file_references_that_cannot_be_followed_are_named() {
    let dir = std::env::temp_dir().join(format!("vti-crg-ref-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cases = [
        (
            "missing.crg",
            "$ROAD_CRG_FILE\n  nowhere/road.crg\n$\n",
            "missing.crg:1: $ROAD_CRG_FILE `nowhere/road.crg`: cannot read",
        ),
        ("loop.crg", "$ROAD_CRG_FILE\nloop.crg\n$\n", "nest deeper than 8 files"),
        ("unset.crg", "$ROAD_CRG_FILE\n $VTI_CRG_NEVER_SET_VARIABLE/road.crg\n$\n", "`VTI_CRG_NEVER_SET_VARIABLE` is not set"),
        ("empty.crg", "$ROAD_CRG_FILE\n$\n", "names no file"),
    ];
    for (name, text, expect) in cases {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        let e = read_crg(&p).unwrap_err().to_string();
        assert!(e.contains(expect), "{name}: expected {expect:?} in {e}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
