//! Validation at the boundary: every input message is checked here before it can touch the
//! terrain. Pure functions, so each rejection class has a unit test.

use vti_ground::TerrainConfig;
use vti_protocol::{ContactHeader, ContactPoint, WheelState, MAX_CONTACTS, PROTOCOL_VERSION};
use vti_terrain::ContactForce;

/// Why an input was rejected. Each kind has its own counter.
#[derive(Debug, Clone, PartialEq)]
pub enum Reject {
    Version {
        got: u32,
    },
    UnknownWheel {
        wheel: u32,
    },
    NotOwner {
        wheel: u32,
    },
    NonFinite {
        index: usize,
        what: &'static str,
    },
    Outside {
        index: usize,
        x: f64,
        y: f64,
    },
    ForceLimit {
        index: usize,
        force_n: f64,
        limit_n: f64,
    },
    /// The sum of a message's force magnitudes over the per-wheel limit (same counter).
    WheelForceLimit {
        total_n: f64,
        limit_n: f64,
    },
    Stale {
        tick: u64,
        expected: u64,
    },
    OutOfOrder {
        tick: u64,
        expected: u64,
    },
    Duplicate {
        tick: u64,
    },
    Malformed {
        detail: String,
    },
}

/// Number of [`Reject`] kinds (size of the counter array).
pub const REJECT_KINDS: usize = 10;

impl Reject {
    /// Index of the kind's counter.
    pub fn kind(&self) -> usize {
        match self {
            Reject::Version { .. } => 0,
            Reject::UnknownWheel { .. } => 1,
            Reject::NotOwner { .. } => 2,
            Reject::NonFinite { .. } => 3,
            Reject::Outside { .. } => 4,
            Reject::ForceLimit { .. } | Reject::WheelForceLimit { .. } => 5,
            Reject::Stale { .. } => 6,
            Reject::OutOfOrder { .. } => 7,
            Reject::Duplicate { .. } => 8,
            Reject::Malformed { .. } => 9,
        }
    }

    /// Counter names, by kind.
    pub const NAMES: [&'static str; REJECT_KINDS] = [
        "version",
        "unknown_wheel",
        "not_owner",
        "non_finite",
        "outside",
        "force_limit",
        "stale",
        "out_of_order",
        "duplicate",
        "malformed",
    ];
}

impl std::fmt::Display for Reject {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Reject::Version { got } => write!(f, "protocol version {got}, the daemon speaks {PROTOCOL_VERSION}"),
            Reject::UnknownWheel { wheel } => write!(f, "wheel {wheel} is not registered"),
            Reject::NotOwner { wheel } => write!(f, "wheel {wheel} belongs to another client"),
            Reject::NonFinite { index, what } => write!(f, "point {index}: non-finite {what}"),
            Reject::Outside { index, x, y } => write!(f, "point {index} at ({x:.3}, {y:.3}) m is outside the terrain"),
            Reject::ForceLimit { index, force_n, limit_n } => {
                write!(f, "point {index}: force {force_n:.1} N over the limit {limit_n:.1} N")
            }
            Reject::WheelForceLimit { total_n, limit_n } => {
                write!(f, "the wheel's forces sum to {total_n:.1} N, over the per-wheel limit {limit_n:.1} N")
            }
            Reject::Stale { tick, expected } => write!(f, "stale tick {tick} (the daemon is at {expected})"),
            Reject::OutOfOrder { tick, expected } => write!(f, "tick {tick} is ahead of the daemon's {expected}"),
            Reject::Duplicate { tick } => write!(f, "second contact message for tick {tick}"),
            Reject::Malformed { detail } => write!(f, "malformed message: {detail}"),
        }
    }
}

/// The wire's contact point as the terrain's contact force.
#[inline]
pub fn contact_from_wire(p: &ContactPoint) -> ContactForce {
    ContactForce { position_m: p.position_m, force_n: [p.force_n[0] as f64, p.force_n[1] as f64, p.force_n[2] as f64] }
}

/// The force limits a contact message is checked against.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForceLimits {
    /// Largest force magnitude on one point, N.
    pub point_n: f64,
    /// Largest sum of the points' force magnitudes in one message (one wheel, one tick), N.
    pub wheel_n: f64,
}

/// Checks a contact message's header and every point; on success appends the contacts to
/// `out` (which is left as it was on failure). A point must press on the soil or slide over
/// it — F_z ≤ 0 (a tire cannot pull soil up) — and stand for an area ≥ 0 (0: a point load,
/// e.g. bulldozing at a rut front).
pub fn check_contacts(
    terrain: &TerrainConfig,
    header: &ContactHeader,
    points: &[ContactPoint],
    limits: ForceLimits,
    out: &mut Vec<ContactForce>,
) -> Result<(), Reject> {
    if header.version != PROTOCOL_VERSION {
        return Err(Reject::Version { got: header.version });
    }
    if header.count as usize != points.len() {
        return Err(Reject::Malformed { detail: format!("header count {} but {} points", header.count, points.len()) });
    }
    if points.len() > MAX_CONTACTS {
        return Err(Reject::Malformed { detail: format!("{} points, at most {MAX_CONTACTS} per message", points.len()) });
    }
    let limit_n = limits.point_n;
    let mut total_n = 0.0;
    for (index, p) in points.iter().enumerate() {
        if p.position_m.iter().any(|v| !v.is_finite()) {
            return Err(Reject::NonFinite { index, what: "position" });
        }
        if p.force_n.iter().any(|v| !v.is_finite())
            || !p.area_m2.is_finite()
            || p.slip_velocity_m_s.iter().any(|v| !v.is_finite())
        {
            return Err(Reject::NonFinite { index, what: "force, area or slip velocity" });
        }
        let f = p.force_n.iter().map(|v| (*v as f64).powi(2)).sum::<f64>().sqrt();
        if f > limit_n {
            return Err(Reject::ForceLimit { index, force_n: f, limit_n });
        }
        total_n += f;
        if p.force_n[2] > 0.0 {
            return Err(Reject::Malformed {
                detail: format!("point {index}: F_z = {} N pulls the soil up (forces on the soil press: F_z ≤ 0)", p.force_n[2]),
            });
        }
        if p.area_m2 < 0.0 {
            return Err(Reject::Malformed { detail: format!("point {index}: area {} m² < 0", p.area_m2) });
        }
        let (x0, y0) = (terrain.origin_m[0], terrain.origin_m[1]);
        let (x1, y1) = (x0 + terrain.columns[0] as f64 * terrain.spacing_m, y0 + terrain.columns[1] as f64 * terrain.spacing_m);
        let (x, y) = (p.position_m[0], p.position_m[1]);
        if !(x >= x0 && x <= x1 && y >= y0 && y <= y1) {
            return Err(Reject::Outside { index, x: p.position_m[0], y: p.position_m[1] });
        }
    }
    if total_n > limits.wheel_n {
        return Err(Reject::WheelForceLimit { total_n, limit_n: limits.wheel_n });
    }
    out.extend(points.iter().map(contact_from_wire));
    Ok(())
}

/// Checks a wheel state's numbers (registration and tick are checked by the daemon).
pub fn check_wheel_state(s: &WheelState) -> Result<(), Reject> {
    if s.version != PROTOCOL_VERSION {
        return Err(Reject::Version { got: s.version });
    }
    let all =
        s.position_m.iter().chain(&s.orientation_wxyz).chain(&s.linear_velocity_m_s).chain(&s.angular_velocity_rad_s).chain([
            &s.radius_m,
            &s.width_m,
            &s.sim_time_s,
        ]);
    if all.into_iter().any(|v| !v.is_finite()) {
        return Err(Reject::NonFinite { index: 0, what: "wheel state" });
    }
    if !(s.radius_m > 0.0 && s.width_m > 0.0 && s.radius_m < 10.0 && s.width_m < 10.0) {
        return Err(Reject::Malformed {
            detail: format!("radius {} m, width {} m (each must be in (0, 10) m)", s.radius_m, s.width_m),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn terrain() -> TerrainConfig {
        TerrainConfig { columns: [10, 10], layers: 3, ..Default::default() }
    }

    fn point(x: f64, fz: f32) -> ContactPoint {
        ContactPoint { position_m: [x, 0.1, 0.0], force_n: [0.0, 0.0, fz], area_m2: 1e-4, slip_velocity_m_s: [0.0; 2] }
    }

    const LIMITS: ForceLimits = ForceLimits { point_n: 1e4, wheel_n: 3e4 };

    fn header(n: usize) -> ContactHeader {
        ContactHeader { version: PROTOCOL_VERSION, wheel_id: 0, tick: 0, count: n as u32, _pad: 0 }
    }

    #[test]
    fn good_contacts_pass_and_convert() {
        let mut out = Vec::new();
        check_contacts(&terrain(), &header(2), &[point(0.1, -10.0), point(0.12, -5.0)], LIMITS, &mut out).unwrap();
        assert_eq!(out.len(), 2);
        assert_eq!(out[1].force_n[2], -5.0);
        // A point load (area 0) and a purely horizontal push are fine.
        let bulldozing = ContactPoint { force_n: [50.0, 0.0, 0.0], area_m2: 0.0, ..point(0.1, 0.0) };
        check_contacts(&terrain(), &header(1), &[bulldozing], LIMITS, &mut out).unwrap();
    }

    #[test]
    fn each_bad_contact_class_is_rejected_and_leaves_the_output_alone() {
        let t = terrain();
        let mut nan = point(0.1, -1.0);
        nan.force_n[1] = f32::NAN;
        let mut inf = point(0.1, -1.0);
        inf.position_m[0] = f64::INFINITY;
        let cases: Vec<(ContactHeader, Vec<ContactPoint>, usize)> = vec![
            (ContactHeader { version: 99, ..header(1) }, vec![point(0.1, -1.0)], 0),
            (header(1), vec![point(0.1, -1.0), nan], 9),
            (header(2), vec![point(0.1, -1.0), nan], 3),
            (header(1), vec![inf], 3),
            (header(2), vec![point(0.1, -1.0), point(5.0, -1.0)], 4),
            (header(1), vec![point(0.1, -2e4)], 5),
            // 4 × 9 kN: each point within its limit, the wheel over its 30 kN.
            (header(4), vec![point(0.1, -9e3); 4], 5),
            (header(1), vec![point(0.1, 5.0)], 9),
            (header(1), vec![ContactPoint { area_m2: -1e-4, ..point(0.1, -1.0) }], 9),
            (header(MAX_CONTACTS + 1), vec![point(0.1, -1e-3); MAX_CONTACTS + 1], 9),
        ];
        for (h, pts, kind) in cases {
            let mut out = vec![ContactForce::default()];
            let err = check_contacts(&t, &h, &pts, LIMITS, &mut out).unwrap_err();
            assert_eq!(err.kind(), kind, "{err}");
            assert_eq!(out.len(), 1, "nothing appended on rejection");
            assert!(!err.to_string().is_empty());
        }
    }

    #[test]
    fn wheel_states_are_checked() {
        let good = WheelState {
            version: PROTOCOL_VERSION,
            radius_m: 0.5,
            width_m: 0.3,
            orientation_wxyz: [1.0, 0.0, 0.0, 0.0],
            ..Default::default()
        };
        check_wheel_state(&good).unwrap();
        assert_eq!(check_wheel_state(&WheelState { version: 0, ..good }).unwrap_err().kind(), 0);
        let mut nan = good;
        nan.linear_velocity_m_s[1] = f64::NAN;
        assert_eq!(check_wheel_state(&nan).unwrap_err().kind(), 3);
        assert_eq!(check_wheel_state(&WheelState { radius_m: 0.0, ..good }).unwrap_err().kind(), 9);
    }
}
