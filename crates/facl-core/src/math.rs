//! The transcendental functions of the game step and the noise, as short polynomials that the
//! CPU engine and the GPU kernel evaluate identically. Twin: `shaders/math.wgsl`.
//!
//! Why not the platform's: each `libm` and each GPU driver rounds differently, so a trial's
//! result would depend on the machine and the two engines would drift apart; with these, they
//! compute the same values (up to a driver's fused multiply-adds). They cost about what glibc's
//! do on the CPU (`cargo bench`, game step). The polynomials are Cephes' single-precision
//! minimax fits (Moshier, "Methods and Programs for Mathematical Functions", 1989), within 1e-7
//! (3e-7, one unit in the last place, for angles near ±π) on the ranges used here; the tests
//! bound their error against the f64 functions.

use std::f32::consts::{FRAC_PI_2, FRAC_PI_4, PI};

/// `tan(π/8)`: above it, `atan(t) = π/4 + atan((t − 1)/(t + 1))` keeps the argument small.
const TAN_PI_8: f32 = 0.414_213_57;

/// Rounds to the nearest integer, halves away from zero, by truncation (a plain conversion on
/// every target; `f32::round` is a library call without SSE4.1).
#[inline]
fn round_to_int(x: f32) -> i32 {
    (x + 0.5f32.copysign(x)) as i32
}

/// The largest integer not above `x` (WGSL's `floor`; `f32::floor` is a library call without
/// SSE4.1). From 2^23 on every f32 is an integer; NaN and ±∞ pass through, as in `floor`.
#[inline]
pub fn floor(x: f32) -> f32 {
    if x.is_nan() || x.abs() >= 8_388_608.0 {
        return x;
    }
    let truncated = x as i32 as f32;
    if truncated > x {
        truncated - 1.0
    } else {
        truncated
    }
}

/// `(sin x, cos x)`. The argument is reduced by the nearest multiple of π/2 in three parts
/// (Cody–Waite; exact for |x| up to a few hundred), then both polynomials on [−π/4, π/4].
#[inline]
pub fn sin_cos(x: f32) -> (f32, f32) {
    let quadrant = round_to_int(x * std::f32::consts::FRAC_2_PI);
    let q = quadrant as f32;
    let r = ((x - q * 1.570_312_5) - q * 4.837_513e-4) - q * 7.549_79e-8;
    let z = r * r;
    let sin = ((-1.951_529_6e-4 * z + 8.332_161e-3) * z - 1.666_665_5e-1) * z * r + r;
    let cos = ((2.443_315_7e-5 * z - 1.388_731_6e-3) * z + 4.166_664_6e-2) * z * z - 0.5 * z + 1.0;
    // Branch-free quadrant fix-up: the noise's angles fall in random quadrants, and a
    // mispredicted branch per draw costs more than the polynomials.
    let (sin, cos) = if quadrant & 1 == 1 {
        (cos, sin)
    } else {
        (sin, cos)
    };
    let sin_sign = if quadrant & 2 == 2 { -1.0 } else { 1.0 };
    let cos_sign = if (quadrant + 1) & 2 == 2 { -1.0 } else { 1.0 };
    (sin_sign * sin, cos_sign * cos)
}

/// The angle of the vector `(x, y)` from the x-axis, in [−π, π] (`atan2(y, x)`; 0 for the zero
/// vector).
#[inline]
pub fn polar_angle(x: f32, y: f32) -> f32 {
    let (ax, ay) = (x.abs(), y.abs());
    let (small, large) = if ay > ax { (ax, ay) } else { (ay, ax) };
    let t = if large > 0.0 { small / large } else { 0.0 };
    let (offset, u) = if t > TAN_PI_8 {
        (FRAC_PI_4, (t - 1.0) / (t + 1.0))
    } else {
        (0.0, t)
    };
    let z = u * u;
    let atan = offset
        + ((((8.053_744_5e-2 * z - 1.387_768_6e-1) * z + 1.997_771_1e-1) * z - 3.333_295e-1)
            * z
            * u
            + u);
    let first_octants = if ay > ax { FRAC_PI_2 - atan } else { atan };
    let half_plane = if x < 0.0 {
        PI - first_octants
    } else {
        first_octants
    };
    half_plane.copysign(y)
}

/// Natural logarithm of a positive normal `x`: `x = m·2^e` with m in [√½, √2), then a
/// polynomial in `m − 1`.
#[inline]
pub fn ln(x: f32) -> f32 {
    let bits = x.to_bits();
    let e = ((bits >> 23) & 0xff) as i32 - 126;
    let m = f32::from_bits((bits & 0x807f_ffff) | 0x3f00_0000);
    // Selects, not a branch: the noise's m is as likely below √½ as above.
    let below = m < std::f32::consts::FRAC_1_SQRT_2;
    let e = if below { e - 1 } else { e };
    let m = if below { m + m - 1.0 } else { m - 1.0 };
    let z = m * m;
    let y = ((((((((7.037_683_6e-2 * m - 1.151_461e-1) * m + 1.167_699_9e-1) * m
        - 1.242_014_1e-1)
        * m
        + 1.424_932_3e-1)
        * m
        - 1.666_805_8e-1)
        * m
        + 2.000_071_4e-1)
        * m
        - 2.499_999_4e-1)
        * m
        + 3.333_333e-1)
        * m
        * z;
    let e = e as f32;
    let y = y - 2.121_944_4e-4 * e - 0.5 * z;
    m + y + 0.693_359_4 * e
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Evenly spaced points of [lo, hi].
    fn grid(lo: f64, hi: f64, n: usize) -> impl Iterator<Item = f64> {
        (0..=n).map(move |k| lo + (hi - lo) * k as f64 / n as f64)
    }

    #[test]
    fn sin_cos_within_1e7_on_the_headings_and_noise_angles() {
        let mut worst = 0.0f64;
        for x in grid(
            -4.0 * std::f64::consts::PI,
            4.0 * std::f64::consts::PI,
            200_000,
        ) {
            let (s, c) = sin_cos(x as f32);
            let x = x as f32 as f64;
            worst = worst
                .max((s as f64 - x.sin()).abs())
                .max((c as f64 - x.cos()).abs());
        }
        assert!(worst < 1e-7, "max error {worst:e}");
        assert_eq!(sin_cos(0.0), (0.0, 1.0));
    }

    #[test]
    fn polar_angle_within_3e7_in_every_quadrant() {
        let mut worst = 0.0f64;
        for angle in grid(-std::f64::consts::PI, std::f64::consts::PI, 100_000) {
            for radius in [1e-3, 0.7, 15.0, 4e3] {
                let (x, y) = ((radius * angle.cos()) as f32, (radius * angle.sin()) as f32);
                let exact = (y as f64).atan2(x as f64);
                worst = worst.max((polar_angle(x, y) as f64 - exact).abs());
            }
        }
        // One unit in the last place of π is 2.4e-7.
        assert!(worst < 3e-7, "max error {worst:e}");
        assert_eq!(polar_angle(1.0, 0.0), 0.0);
        assert_eq!(polar_angle(-1.0, 0.0), PI);
        assert_eq!(polar_angle(0.0, 2.0), FRAC_PI_2);
        assert_eq!(polar_angle(0.0, 0.0), 0.0);
    }

    #[test]
    fn ln_within_1e7_relative_over_the_box_muller_range() {
        // u1 = k / 2^24 for k = 1 ..= 2^24: every one of them.
        let mut worst = 0.0f64;
        for k in 1..=(1u32 << 24) {
            let u = k as f32 / 16_777_216.0;
            let exact = (u as f64).ln();
            let error = (ln(u) as f64 - exact).abs() / exact.abs().max(1.0);
            worst = worst.max(error);
        }
        assert!(worst < 1e-7, "max error {worst:e}");
        assert_eq!(ln(1.0), 0.0);
    }

    #[test]
    fn floor_is_exact() {
        for x in grid(-1000.0, 1000.0, 100_000) {
            assert_eq!(floor(x as f32), (x as f32).floor(), "{x}");
        }
        for x in [
            -0.5,
            3.0,
            8_388_607.5,
            -8_388_607.5,
            1e30,
            -3e38,
            f32::INFINITY,
        ] {
            assert_eq!(floor(x), x.floor(), "{x}");
        }
        assert!(floor(f32::NAN).is_nan());
    }
}
