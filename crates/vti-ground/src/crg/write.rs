//! Writing a road as CRG (for round trips and test data).

use super::{CrgFormat, CrgRoad};
use std::path::Path;

/// Writes a road as CRG in `format` (phi, slope and banking channels, long sections at their
/// v positions). For round trips and test data.
pub fn write_crg(path: &Path, road: &CrgRoad, format: CrgFormat) -> std::io::Result<()> {
    std::fs::write(path, crg_bytes(road, format))
}

/// The bytes [`write_crg`] writes.
pub fn crg_bytes(road: &CrgRoad, format: CrgFormat) -> Vec<u8> {
    use std::fmt::Write as _;
    let nu = road.nu();
    let nv = road.v_m.len();
    let mut h = String::new();
    let _ = writeln!(h, "$CT\nCRG file written by VTI\n$\n$ROAD_CRG");
    let kv = |h: &mut String, k: &str, v: f64| {
        let _ = writeln!(h, "{k:<26}= {v:e}");
    };
    kv(&mut h, "reference_line_start_u", road.u0_m);
    kv(&mut h, "reference_line_end_u", road.u0_m + (nu - 1) as f64 * road.du_m);
    kv(&mut h, "reference_line_increment", road.du_m);
    kv(&mut h, "reference_line_start_x", road.start_xy_m[0]);
    kv(&mut h, "reference_line_start_y", road.start_xy_m[1]);
    let (refxy, last) = (road.reference_xy(), nu - 1);
    kv(&mut h, "long_section_v_right", road.v_m[0]);
    // (The C library clips v for banking at the left edge's key: the road's own clip, which
    // beyond the road's left edge changes nothing.)
    kv(&mut h, "long_section_v_left", road.bank_v_max_m.min(road.v_m[nv - 1]));
    kv(&mut h, "reference_line_end_x", refxy[last][0]);
    kv(&mut h, "reference_line_end_y", refxy[last][1]);
    kv(&mut h, "reference_line_start_z", road.ref_z_m[0]);
    kv(&mut h, "reference_line_end_z", road.ref_z_m[last]);
    // The C library applies slope and banking only when the header declares them.
    kv(&mut h, "reference_line_start_s", (road.ref_z_m[1] - road.ref_z_m[0]) / road.du_m);
    kv(&mut h, "reference_line_end_s", (road.ref_z_m[last] - road.ref_z_m[last - 1]) / road.du_m);
    kv(&mut h, "reference_line_start_b", road.bank[0]);
    kv(&mut h, "reference_line_end_b", road.bank[last]);
    // OpenCRG takes the heading at the first section from here (the phi channel's first value
    // is unused).
    kv(&mut h, "reference_line_start_phi", road.phi_rad[0]);
    kv(&mut h, "reference_line_end_phi", road.phi_rad[road.phi_rad.len() - 1]);
    let _ = writeln!(h, "$\n$KD_DEFINITION\n#:{}", format.name());
    let _ = writeln!(h, "U:reference line u,m,{:e},{:e}", road.u0_m, road.du_m);
    let _ = writeln!(h, "D:reference line phi,rad\nD:reference line slope,m/m\nD:reference line banking,m/m");
    for v in &road.v_m {
        let _ = writeln!(h, "D:long section at v = {v:e},m");
    }
    let _ = writeln!(h, "$\n{}", "$".repeat(72));
    let mut records: Vec<f64> = Vec::with_capacity(nu * (nv + 3));
    for i in 0..nu {
        let (phi, slope) = if i == 0 {
            (f64::NAN, f64::NAN)
        } else {
            (road.phi_rad[i - 1], (road.ref_z_m[i] - road.ref_z_m[i - 1]) / road.du_m)
        };
        records.extend([phi, slope, road.bank[i]]);
        records.extend(&road.z_m[i * nv..(i + 1) * nv]);
    }
    let mut out = h.into_bytes();
    match format.text_layout() {
        Some((width, per_line)) => {
            let mut s = String::new();
            for rec in records.chunks(nv + 3) {
                for line in rec.chunks(per_line) {
                    for &v in line {
                        if v.is_nan() {
                            s.push_str(&"*".repeat(width));
                        } else {
                            // Scientific notation that fits the field with the most digits.
                            let digits = width - 8;
                            let _ = write!(s, "{:>width$}", format!("{v:.digits$e}"));
                        }
                    }
                    s.push('\n');
                }
            }
            out.extend(s.into_bytes());
        }
        None => {
            for v in records {
                if format == CrgFormat::Krbi {
                    out.extend((v as f32).to_be_bytes());
                } else {
                    out.extend(v.to_be_bytes());
                }
            }
        }
    }
    out
}
