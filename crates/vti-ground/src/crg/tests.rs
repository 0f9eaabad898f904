//! Tests of the CRG reader (kept beside it: they reach its private parts).
use super::raster::RING_CELLS;
use super::*;
use crate::heightmap::Budget;

fn road() -> CrgRoad {
    let (nu, v) = (6, vec![-1.5, -0.5, 0.0, 0.75, 1.5]);
    let z = (0..nu * v.len()).map(|k| ((k * 37 % 11) as f64 - 5.0) * 0.01).collect();
    CrgRoad {
        u0_m: 2.0,
        du_m: 0.5,
        v_m: v,
        z_m: z,
        start_xy_m: [10.0, -4.0],
        phi_rad: vec![0.3, 0.32, 0.35, 0.33, 0.3],
        ref_z_m: vec![1.0, 1.01, 1.03, 1.02, 1.0, 0.99],
        bank: vec![0.02, 0.02, 0.01, 0.0, -0.01, -0.01],
        end_xy_m: None,
        bank_v_max_m: 1.5,
    }
}

#[test]
fn round_trip_in_each_format() {
    let r = road();
    for (fmt, tol) in [(CrgFormat::Kdbi, 1e-12), (CrgFormat::Ldfi, 1e-10), (CrgFormat::Lrfi, 1e-3), (CrgFormat::Krbi, 1e-6)] {
        let back = parse_crg(Path::new("rt.crg"), &crg_bytes(&r, fmt)).unwrap_or_else(|e| panic!("{fmt:?}: {e}"));
        assert_eq!(back.v_m.len(), r.v_m.len());
        for u in [2.0, 2.3, 3.1, 4.5] {
            for v in [-1.5, -0.2, 0.6, 1.5] {
                let (a, b) = (r.uv_to_z(u, v).unwrap(), back.uv_to_z(u, v).unwrap());
                assert!((a - b).abs() < tol * 10.0, "{fmt:?} z({u}, {v}): {a} vs {b}");
                let (p, q) = (r.uv_to_xy(u, v).unwrap(), back.uv_to_xy(u, v).unwrap());
                assert!((p[0] - q[0]).abs() + (p[1] - q[1]).abs() < tol * 100.0, "{fmt:?} xy");
            }
        }
    }
}

#[test]
fn straight_road_rasterises_to_its_own_bilinear_heights() {
    let mut r = road();
    r.phi_rad = vec![0.4; 5];
    let map = r.to_heightmap(0.05, Budget::default()).unwrap();
    // On a straight road every quad is a rectangle: raster cell centres carry uv_to_z exactly.
    let (c, s) = (0.4f64.cos(), 0.4f64.sin());
    let mut checked = 0;
    for (k, &h) in map.heights_m.iter().enumerate() {
        if h.is_nan() {
            continue;
        }
        let x = map.corner_m[0] + ((k % map.size[0]) as f64 + 0.5) * 0.05 - 10.0;
        let y = map.corner_m[1] + ((k / map.size[0]) as f64 + 0.5) * 0.05 + 4.0;
        let (u, v) = (2.0 + x * c + y * s, -x * s + y * c);
        match r.uv_to_z(u, v) {
            Some(z) => {
                assert!((z - h).abs() < 1e-9, "{h} vs {z}");
                checked += 1;
            }
            None => {
                // The outer ring: within RING_CELLS cells of the road.
                let (u1, v0, v1) = (r.u0_m + (r.nu() - 1) as f64 * r.du_m, r.v_m[0], r.v_m[r.v_m.len() - 1]);
                let out = (r.u0_m - u).max(u - u1).max(v0 - v).max(v - v1);
                assert!(out > 0.0 && out <= RING_CELLS * 0.05 + 1e-9, "a raster cell {out} m off the road");
            }
        }
    }
    // The road covers 2.5 m × 3 m.
    assert!((checked as f64 * 0.0025 - 7.5).abs() < 0.3, "{checked}");
}

#[test]
fn malformed_files_are_refused_by_line() {
    let good = String::from_utf8(crg_bytes(&road(), CrgFormat::Ldfi)).unwrap();
    let cases = [
        (good.replace("#:LDFI", "#:XXXX"), "data format `XXXX`"),
        (good.replace("D:reference line banking", "D:bogus channel"), "unknown data channel `bogus channel`"),
        (good.replace("reference_line_increment  = 5e-1", "reference_line_increment  = -1"), "must be > 0"),
        (good.replace(&"$".repeat(72), "* no end"), "ends the header"),
        (good.replace("$KD_DEFINITION", "$ROAD_CRG_MODS\ngrid_nan_mode = 7\n$\n$KD_DEFINITION"), "grid_nan_mode = 7"),
        (good.replace("$KD_DEFINITION", "$ROAD_CRG_MODS\nscale_width = -1\n$\n$KD_DEFINITION"), "scale_width = -1 must be > 0"),
        (good.replace("$KD_DEFINITION", "$ROAD_CRG_MODS\nrefpoint_u = 99\n$\n$KD_DEFINITION"), "is not on the road"),
        (good.replace("$KD_DEFINITION", "$ROAD_CRG_FILE\n$\n$KD_DEFINITION"), "cannot hold data"),
        (good[..good.len() - 30].to_string(), "line"),
        (good.replacen("2.000000000000e-2", "2.0000000x0000e-2", 1), "not a number"),
    ];
    for (text, expect) in cases {
        let msg = parse_crg(Path::new("bad.crg"), text.as_bytes()).map(|_| ()).expect_err(expect).to_string();
        assert!(msg.contains("bad.crg") && msg.contains(expect), "expected {expect:?} in {msg}");
    }
    let bin = crg_bytes(&road(), CrgFormat::Kdbi);
    let msg = parse_crg(Path::new("b.crg"), &bin[..bin.len() - 9]).unwrap_err().to_string();
    assert!(msg.contains("truncated"), "{msg}");
}

#[test]
fn fuzzed_files_give_errors_not_panics() {
    let mut next = crate::fuzz_rng(0x853c49e6748fea9bu64);
    for fmt in [CrgFormat::Lrfi, CrgFormat::Kdbi] {
        let good = crg_bytes(&road(), fmt);
        for _ in 0..1500 {
            let mut b = good.clone();
            for _ in 0..1 + next() % 4 {
                let i = (next() as usize) % b.len();
                match next() % 3 {
                    0 => b[i] = next() as u8,
                    1 => b[i] = b"0123456789.-e*$=\n "[(next() % 18) as usize],
                    _ => b.truncate(i),
                }
                if b.is_empty() {
                    break;
                }
            }
            if let Ok(r) = parse_crg(Path::new("f.crg"), &b) {
                assert_eq!(r.z_m.len(), r.nu() * r.v_m.len());
                let _ = (r.uv_to_z(2.5, 0.0), r.uv_to_xy(2.5, 0.1));
            }
        }
    }
}
