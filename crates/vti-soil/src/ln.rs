//! The natural logarithm the element law takes (docs/PHYSICS.md §3.4), written without a
//! branch so that a loop of them over a column's layers vectorises.
//!
//! The argument reduction and the polynomial are those of fdlibm's `e_log.c` (Sun
//! Microsystems, 1993; the same in FreeBSD's msun and musl): x = 2^k (1 + f) with
//! √2/2 ≤ 1 + f < √2, s = f/(2 + f), ln(1 + f) = f − (f²/2 − s (f²/2 + R(s²))) with R a degree-7
//! polynomial in s², and k ln 2 in two parts, the high one exact for any k. fdlibm bounds its
//! error below 1 ulp; its tests check it within 1 ulp of the standard library's `f64::ln`
//! over the whole positive range. fdlibm's special cases become selects: a subnormal input
//! is scaled by 2^54 first; 0 gives −∞, a negative number or NaN gives NaN, +∞ gives +∞.
//!
//! Why not `f64::ln`: that is a call into the C library for every element, which stops the
//! loop over the layers from vectorising and was a tenth of the soil step (BENCHMARKS.md).

// fdlibm's constants, by their bits (its comments give the same): ln 2 in a high part with
// the low 32 bits of its mantissa zero (so k·LN2_HI is exact for |k| < 2^11) and the rest.
const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
// R(z) ≈ Lg1 z + Lg2 z² + … + Lg7 z⁷, |error| < 2^−58.45 on [0, 0.1716].
const LG1: f64 = f64::from_bits(0x3fe5_5555_5555_5593);
const LG2: f64 = f64::from_bits(0x3fd9_9999_9997_fa04);
const LG3: f64 = f64::from_bits(0x3fd2_4924_9422_9359);
const LG4: f64 = f64::from_bits(0x3fcc_71c5_1d8e_78af);
const LG5: f64 = f64::from_bits(0x3fc7_4664_96cb_03de);
const LG6: f64 = f64::from_bits(0x3fc3_9a09_d078_c69f);
const LG7: f64 = f64::from_bits(0x3fc2_f112_df3e_5244);
/// 2^54, which makes a subnormal normal.
const TWO54: f64 = 18_014_398_509_481_984.0;
/// 2^52 + 1023: an exponent field e in the low bits of 2^52's mantissa, minus this, is e − 1023.
const EXPONENT_MAGIC: f64 = 4_503_599_627_371_519.0;

/// ln(x), within 1 ulp, with no branch (only selects): a loop of them vectorises. The same
/// special values as `f64::ln`.
#[inline(always)]
pub fn ln(x: f64) -> f64 {
    let subnormal = x < f64::MIN_POSITIVE;
    let v = reduced(if subnormal { x * TWO54 } else { x }, if subnormal { 54.0 } else { 0.0 });
    // fdlibm's special cases.
    let v = if x == f64::INFINITY { x } else { v };
    let v = if x == 0.0 { f64::NEG_INFINITY } else { v };
    if (x < 0.0) | x.is_nan() {
        f64::NAN
    } else {
        v
    }
}

/// [`ln`] of a normal positive x or +∞, to the bit, with fewer selects (for a caller that
/// uses only such inputs' logarithms, like the rebound term's σ/σ_ref > 1); any other input
/// gives an unspecified number (never a panic).
#[inline(always)]
pub fn ln_normal(x: f64) -> f64 {
    let v = reduced(x, 0.0);
    if x == f64::INFINITY {
        x
    } else {
        v
    }
}

/// fdlibm's logarithm of a normal positive `xs` = x·2^`scaled` (`scaled` 54 for a subnormal
/// x brought up, else 0).
#[inline(always)]
fn reduced(xs: f64, scaled: f64) -> f64 {
    let bits = xs.to_bits();
    // The high word: exponent field and the top 20 bits of the mantissa (sign 0 for x > 0).
    let hx = bits >> 32;
    let m = hx & 0x000f_ffff;
    // 0x100000 where 1 + mantissa ≥ √2: that x is halved (its exponent one more), so that
    // 1 + f lies in [√2/2, √2).
    let i = (m + 0x9_5f64) & 0x10_0000;
    let y = f64::from_bits(((m | (i ^ 0x3ff0_0000)) << 32) | (bits & 0xffff_ffff));
    // k = exponent field (+1 where halved) − 1023 − `scaled`, exactly, as f64 without an
    // integer conversion (AVX2 has none for 64-bit lanes).
    let field = (hx >> 20) + (i >> 20);
    let k = f64::from_bits(0x4330_0000_0000_0000 | field) - EXPONENT_MAGIC - scaled;
    let f = y - 1.0;
    let s = f / (2.0 + f);
    let z = s * s;
    let w = z * z;
    let t1 = w * (LG2 + w * (LG4 + w * LG6));
    let t2 = z * (LG1 + w * (LG3 + w * (LG5 + w * LG7)));
    let r = t2 + t1;
    let hfsq = 0.5 * f * f;
    k * LN2_HI - ((hfsq - (s * (hfsq + r) + k * LN2_LO)) - f)
}

#[cfg(test)]
mod tests {
    use super::{ln, ln_normal};

    /// The distance in ulps between two finite numbers of the same sign.
    fn ulps(a: f64, b: f64) -> u64 {
        if a == b {
            return 0;
        }
        assert_eq!(a.is_sign_negative(), b.is_sign_negative(), "{a} and {b} differ in sign");
        a.to_bits().abs_diff(b.to_bits())
    }

    /// A deterministic stream of 64-bit numbers (splitmix64).
    fn stream(mut state: u64) -> impl FnMut() -> u64 {
        move || {
            state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            z ^ (z >> 31)
        }
    }

    #[test]
    fn within_one_ulp_of_the_standard_logarithm_over_every_positive_binade() {
        // Random bit patterns of every positive finite number (subnormals included): every
        // exponent and mantissa equally likely.
        let mut next = stream(11);
        let (mut worst, mut differ) = (0, 0);
        for _ in 0..400_000 {
            let x = f64::from_bits(next() % 0x7ff0_0000_0000_0000);
            if x == 0.0 {
                continue;
            }
            let u = ulps(ln(x), x.ln());
            if x >= f64::MIN_POSITIVE {
                assert_eq!(ln_normal(x).to_bits(), ln(x).to_bits(), "ln_normal({x:e})");
            }
            worst = worst.max(u);
            differ += usize::from(u > 0);
        }
        assert!(worst <= 1, "{worst} ulps");
        // Not the standard function by another name: it rounds differently now and then.
        assert!(differ > 0);
    }

    #[test]
    fn within_one_ulp_near_one_and_about_the_reduction_bound() {
        // Where ln x → 0 (relative accuracy is hardest: the element law's σ/σ_ref just above
        // 1) and about √2, where the reduction halves x.
        let mut next = stream(5);
        for centre in [1.0, std::f64::consts::SQRT_2, 0.5 * std::f64::consts::SQRT_2, 2.0, 0.5] {
            for _ in 0..50_000 {
                let scale = 10f64.powf(-16.0 * (next() >> 11) as f64 / (1u64 << 53) as f64);
                let sign = if next() & 1 == 0 { 1.0 } else { -1.0 };
                let x = centre * (1.0 + sign * scale);
                assert!(ulps(ln(x), x.ln()) <= 1, "ln({x:e}) = {} against {}", ln(x), x.ln());
            }
        }
    }

    #[test]
    fn closed_forms_and_special_values() {
        assert_eq!(ln(1.0), 0.0);
        assert!(ln(1.0).is_sign_positive());
        for k in -1074..1024 {
            // ln 2^k = k ln 2: the reduction's k·ln2 exactly, nothing from the polynomial.
            let x = if k >= -1022 { f64::from_bits(((k + 1023) as u64) << 52) } else { f64::from_bits(1 << (k + 1074)) };
            assert!(ulps(ln(x), k as f64 * std::f64::consts::LN_2) <= 1, "ln 2^{k}");
        }
        assert!(ulps(ln(std::f64::consts::E), 1.0) <= 1);
        assert!(ulps(ln(10.0), std::f64::consts::LN_10) <= 1);
        assert_eq!(ln(0.0), f64::NEG_INFINITY);
        assert_eq!(ln(-0.0), f64::NEG_INFINITY);
        assert_eq!(ln(f64::INFINITY), f64::INFINITY);
        assert_eq!(ln_normal(f64::INFINITY), f64::INFINITY);
        assert!(ln(-1.0).is_nan());
        assert!(ln(f64::NEG_INFINITY).is_nan());
        assert!(ln(f64::NAN).is_nan());
        assert!(ulps(ln(f64::MAX), f64::MAX.ln()) <= 1);
        assert!(ulps(ln(f64::MIN_POSITIVE), f64::MIN_POSITIVE.ln()) <= 1);
        assert!(ulps(ln(f64::from_bits(1)), f64::from_bits(1).ln()) <= 1);
    }

    #[test]
    fn a_loop_of_them_is_the_scalar_function_lane_by_lane() {
        // The form the element loop uses: the same bits whether inlined into a loop (which
        // vectorises) or called on its own.
        let xs: Vec<f64> = (0..1000).map(|n| 1.0 + n as f64 * 0.37).collect();
        let mut out = vec![0.0; xs.len()];
        for (o, &x) in out.iter_mut().zip(&xs) {
            *o = ln(x);
        }
        for (&o, &x) in out.iter().zip(&xs) {
            assert_eq!(o.to_bits(), std::hint::black_box(ln)(x).to_bits());
        }
    }
}
