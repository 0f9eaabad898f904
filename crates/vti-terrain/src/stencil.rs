//! The bilinear stencil between cell centres, one for every grid in the crate (heightmaps,
//! the load distribution, the terrain's surface queries, the GPU's contact window).

/// Along one axis of `n` cell centres, the two centres around centre coordinate `g` (0 at the
/// first centre, 1 at the next) and the weight of the second: `g` is clamped onto the first
/// and last centres, so the outermost half cells are flat. A single centre is its own
/// neighbour (weight 0).
#[inline]
pub fn axis(g: f64, n: usize) -> (usize, usize, f64) {
    if n < 2 {
        return (0, 0, 0.0);
    }
    // Through i64, whose conversions are one instruction each on baseline x86-64 (usize's are
    // several; `floor` a libm call): the same values, since 0 ≤ g ≤ n − 1 < 2⁵³ after the
    // clamp, where truncation is the floor (a NaN gives 0 either way).
    let g = g.clamp(0.0, (n - 1) as i64 as f64);
    let i0 = (g as i64 as usize).min(n - 2);
    (i0, i0 + 1, g - i0 as i64 as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centres_clamp_at_the_edges_and_the_weight_is_the_offset() {
        assert_eq!(axis(0.0, 4), (0, 1, 0.0));
        assert_eq!(axis(1.25, 4), (1, 2, 0.25));
        // The last centre is the second of the last pair, not a pair past the grid.
        assert_eq!(axis(3.0, 4), (2, 3, 1.0));
        // Outside the centres: held at the edge.
        assert_eq!(axis(-0.4, 4), (0, 1, 0.0));
        assert_eq!(axis(7.0, 4), (2, 3, 1.0));
        assert_eq!(axis(0.7, 1), (0, 0, 0.0));
        // Inside, the two centres and the weight put the point back where it was.
        for g in [0.0, 0.3, 1.0, 1.999, 2.5] {
            let (i0, i1, w) = axis(g, 4);
            assert_eq!(i1, i0 + 1);
            assert!((i0 as f64 + w - g).abs() < 1e-15 && (0.0..=1.0).contains(&w), "{g}");
        }
    }

    #[test]
    fn the_conversions_through_i64_give_the_floor_bit_for_bit() {
        // What `axis` computed with `floor` and usize conversions, for any input.
        let by_floor = |g: f64, n: usize| {
            let g = g.clamp(0.0, (n - 1) as f64);
            let i0 = (g.floor() as usize).min(n - 2);
            (i0, i0 + 1, g - i0 as f64)
        };
        let mut g = -3.7f64;
        for n in [2, 3, 1000, 40_000, 1 << 40] {
            for k in 0..20_000 {
                g = (g * 1.37 + 0.61 * k as f64).rem_euclid(n as f64 + 9.0) - 4.0;
                for x in [g, g.trunc(), f64::NAN, f64::INFINITY, -0.0, (n - 1) as f64 - 1e-9] {
                    let (a, b) = (axis(x, n), by_floor(x, n));
                    assert_eq!((a.0, a.1, a.2.to_bits()), (b.0, b.1, b.2.to_bits()), "g = {x}, n = {n}");
                }
            }
        }
    }
}
