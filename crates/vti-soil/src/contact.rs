//! The contact stress under an agricultural tyre from its data sheet (Keller 2005, Biosystems
//! Engineering 92; the model SoilFlex and Terranimo use; docs/PHYSICS.md §5.2): peak stress
//! and footprint length from the inflation and recommended pressures, a superellipse
//! footprint, the stress falling off along the travel direction by a power α and across it by
//! a transverse profile peaking toward the tyre's shoulders; α is chosen so the footprint
//! carries the wheel load.

use crate::params::ParamError;

/// A tyre's data-sheet values and its load.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tyre {
    /// Wheel load F, kN.
    pub load_kn: f64,
    /// Section width b, m.
    pub width_m: f64,
    /// Overall diameter d, m.
    pub diameter_m: f64,
    /// Inflation pressure p_i, kPa.
    pub inflation_kpa: f64,
    /// Recommended inflation pressure for the load p_r, kPa.
    pub recommended_kpa: f64,
}

/// The footprint and its stress field: x along the travel direction, y across it, from the
/// footprint's centre (m); stresses in kPa.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Footprint {
    /// Peak stress σ_max, kPa.
    pub sigma_max_kpa: f64,
    /// Footprint length L, m.
    pub length_m: f64,
    /// Width b, m.
    pub width_m: f64,
    /// Superellipse exponent n.
    pub n: f64,
    /// Decay exponent along the travel direction α.
    pub alpha: f64,
    /// Transverse decay δ, 1/m, and the factor C that makes the transverse profile's peak 1.
    pub delta: f64,
    pub c: f64,
}

fn range(field: &'static str, v: f64, lo: f64, hi: f64) -> Result<f64, ParamError> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(v)
    } else {
        Err(ParamError::OutOfRange { field, value: v, min: lo, max: hi })
    }
}

impl Footprint {
    /// Keller's (2005) footprint of `tyre`. Errors name an input out of the model's range,
    /// or say why the load cannot be carried (the peak stress would have to be exceeded).
    pub fn keller_2005(tyre: &Tyre) -> Result<Footprint, ParamError> {
        let f = range("load_kn", tyre.load_kn, 0.1, 200.0)?;
        let b = range("width_m", tyre.width_m, 0.1, 1.2)?;
        let d = range("diameter_m", tyre.diameter_m, 0.3, 2.5)?;
        let pi = range("inflation_kpa", tyre.inflation_kpa, 20.0, 500.0)?;
        let pr = range("recommended_kpa", tyre.recommended_kpa, 20.0, 500.0)?;
        let ratio = (pi / pr).ln();
        let sigma_max_kpa = 34.4 + 1.13 * pi + 0.72 * f - 33.4 * ratio;
        let length_m = 0.47 + 0.11 * d * d - 0.16 * ratio;
        if sigma_max_kpa <= 0.0 || length_m <= 0.0 {
            return Err(ParamError::Inconsistent(format!(
                "the tyre's footprint comes out as σ_max = {sigma_max_kpa:.1} kPa, L = {length_m:.3} m: the inflation \
                 pressure is far from the recommended one"
            )));
        }
        let n = 2.1 * (b * d).powi(2) + 2.0;
        let delta = 9.3 - 7.3 * b;
        // The transverse profile g(s) = s·e^(−δs), s = b/2 − |y|, peaks at s = 1/δ (or at the
        // centre line when that lies beyond it); C makes the peak 1.
        let s_peak = if delta > 0.0 && 1.0 / delta <= b / 2.0 { 1.0 / delta } else { b / 2.0 };
        let c = 1.0 / (s_peak * (-delta * s_peak).exp());
        let mut fp = Footprint { sigma_max_kpa, length_m, width_m: b, n, alpha: 1.0, delta, c };
        // ∬σ = σ_max · α/(α + 1) · ∫ 2 l(y) C g(y) dy: α from the load.
        let full = fp.sigma_max_kpa * fp.transverse_integral();
        let r = f / full;
        if r >= 1.0 {
            return Err(ParamError::Inconsistent(format!(
                "a {f} kN load needs more than the footprint can carry at σ_max = {sigma_max_kpa:.1} kPa ({full:.1} kN): \
                 check the load and the pressures"
            )));
        }
        fp.alpha = r / (1.0 - r);
        Ok(fp)
    }

    /// Half-length of the footprint at lateral position y, m.
    pub fn half_length(&self, y: f64) -> f64 {
        let t = (2.0 * y.abs() / self.width_m).min(1.0);
        self.length_m / 2.0 * (1.0 - t.powf(self.n)).max(0.0).powf(1.0 / self.n)
    }

    /// The transverse profile C·s·e^(−δs), s = b/2 − |y| (1 at its peak).
    fn transverse(&self, y: f64) -> f64 {
        let s = (self.width_m / 2.0 - y.abs()).max(0.0);
        self.c * s * (-self.delta * s).exp()
    }

    /// ∫ 2 l(y) C g(y) dy over the width, m² (Gauss–Legendre, 200 points a half).
    fn transverse_integral(&self) -> f64 {
        let gl = crate::quadrature::GaussLegendre::new(200);
        2.0 * gl.integrate(0.0, self.width_m / 2.0, |y| 2.0 * self.half_length(y) * self.transverse(y))
    }

    /// Contact stress at (x, y) from the footprint's centre, kPa (0 outside).
    pub fn stress_kpa(&self, x: f64, y: f64) -> f64 {
        let l = self.half_length(y);
        if l <= 0.0 || x.abs() >= l {
            return 0.0;
        }
        self.sigma_max_kpa * (1.0 - (x.abs() / l).powf(self.alpha)) * self.transverse(y)
    }

    /// The load the footprint carries, kN (∬σ dA by the closed form in x).
    pub fn load_kn(&self) -> f64 {
        self.sigma_max_kpa * self.alpha / (self.alpha + 1.0) * self.transverse_integral()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    /// A tractor rear tyre: 35 kN, 0.6 m wide, 1.7 m diameter, 100 kPa (recommended 80).
    fn tractor() -> Tyre {
        Tyre { load_kn: 35.0, width_m: 0.6, diameter_m: 1.7, inflation_kpa: 100.0, recommended_kpa: 80.0 }
    }

    /// Keller's closed forms by hand: σ_max = 34.4 + 113 + 25.2 − 33.4 ln 1.25 = 165.147 kPa;
    /// L = 0.47 + 0.11·2.89 − 0.16 ln 1.25 = 0.752197 m; n = 2.1·1.02² + 2 = 4.18484;
    /// δ = 9.3 − 4.38 = 4.92 1/m.
    #[test]
    fn the_data_sheet_gives_keller_s_closed_forms() {
        let f = Footprint::keller_2005(&tractor()).unwrap();
        assert_relative_eq!(f.sigma_max_kpa, 165.147, max_relative = 1e-5);
        assert_relative_eq!(f.length_m, 0.752197, max_relative = 1e-5);
        assert_relative_eq!(f.n, 4.18484, max_relative = 1e-5);
        assert_relative_eq!(f.delta, 4.92, max_relative = 1e-12);
        // The transverse profile peaks at 1 at s = 1/δ from the edge.
        assert_relative_eq!(f.transverse(0.3 - 1.0 / 4.92), 1.0, max_relative = 1e-12);
        assert!(f.transverse(0.3 - 0.5 / 4.92) < 1.0 && f.transverse(0.0) < 1.0);
    }

    /// The footprint carries the wheel load (its α is chosen so), checked by a midpoint sum of
    /// the stress field on a 2 mm grid; the stress is σ_max at most and 0 outside.
    #[test]
    fn the_footprint_carries_the_load() {
        for t in [tractor(), Tyre { load_kn: 8.0, width_m: 0.3, diameter_m: 0.9, inflation_kpa: 160.0, recommended_kpa: 160.0 }] {
            let f = Footprint::keller_2005(&t).unwrap();
            assert_relative_eq!(f.load_kn(), t.load_kn, max_relative = 1e-9);
            let h = 0.002;
            let (mut sum, mut peak) = (0.0, 0.0f64);
            let (nx, ny) = ((f.length_m / h).ceil() as i64, (f.width_m / h).ceil() as i64);
            for a in -nx..nx {
                for c in -ny..ny {
                    let s = f.stress_kpa((a as f64 + 0.5) * h, (c as f64 + 0.5) * h);
                    sum += s * h * h;
                    peak = peak.max(s);
                }
            }
            assert!((sum / t.load_kn - 1.0).abs() < 5e-3, "{t:?}: ∬σ = {sum} kN");
            assert!(peak <= f.sigma_max_kpa && peak > 0.9 * f.sigma_max_kpa);
            assert_eq!(f.stress_kpa(f.length_m, 0.0), 0.0);
            assert_eq!(f.stress_kpa(0.0, f.width_m), 0.0);
        }
    }

    #[test]
    fn impossible_tyres_are_refused_by_name() {
        let e = Footprint::keller_2005(&Tyre { width_m: 5.0, ..tractor() }).unwrap_err().to_string();
        assert!(e.contains("width_m"), "{e}");
        let e = Footprint::keller_2005(&Tyre { load_kn: 190.0, ..tractor() }).unwrap_err().to_string();
        assert!(e.contains("more than the footprint can carry"), "{e}");
    }
}
