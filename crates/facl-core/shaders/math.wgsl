// The transcendental functions of the game step and the noise, the twin of `src/math.rs`:
// the same Cephes polynomials and argument reductions, so that both engines compute the same
// values instead of each platform's own sin, cos, atan2 and log. `floor` is exact and serves as
// a builtin. WGSL guarantees `sqrt` only to inverseSqrt's accuracy and `/` to 2.5 ULP: lavapipe
// rounds both as IEEE does (as Rust), a hardware GPU may differ by ULPs, which the agreement
// tests' tolerances allow. Which rules fire at an exact MF centre depends on that division.

const PI: f32 = 3.14159265358979323846;
const TAU: f32 = 6.28318530717958647692;
const FRAC_2_PI: f32 = 0.63661975;
const TAN_PI_8: f32 = 0.41421357;

// Nearest integer, halves away from zero, by truncation (Rust `round_to_int`).
fn round_to_int(x: f32) -> i32 {
    return i32(x + select(0.5, -0.5, x < 0.0));
}

// (sin x, cos x): reduction by the nearest multiple of π/2 in three parts, then both
// polynomials on [−π/4, π/4].
fn sin_cos(x: f32) -> vec2<f32> {
    let quadrant = round_to_int(x * FRAC_2_PI);
    let q = f32(quadrant);
    let r = ((x - q * 1.5703125) - q * 4.837513e-4) - q * 7.54979e-8;
    let z = r * r;
    let s = ((-1.9515296e-4 * z + 8.332161e-3) * z - 1.6666655e-1) * z * r + r;
    let c = ((2.4433157e-5 * z - 1.3887316e-3) * z + 4.1666646e-2) * z * z - 0.5 * z + 1.0;
    // Branch-free quadrant fix-up, as in Rust.
    let odd = (quadrant & 1) == 1;
    let sin_sign = select(1.0, -1.0, (quadrant & 2) == 2);
    let cos_sign = select(1.0, -1.0, ((quadrant + 1) & 2) == 2);
    return vec2<f32>(sin_sign * select(s, c, odd), cos_sign * select(c, s, odd));
}

// The angle of the vector (x, y) from the x-axis, in [−π, π] (atan2(y, x); 0 for the zero
// vector).
fn polar_angle(x: f32, y: f32) -> f32 {
    let ax = abs(x);
    let ay = abs(y);
    let steep = ay > ax;
    let small = select(ay, ax, steep);
    let large = select(ax, ay, steep);
    let t = select(0.0, small / large, large > 0.0);
    let reduced = t > TAN_PI_8;
    let offset = select(0.0, PI / 4.0, reduced);
    let u = select(t, (t - 1.0) / (t + 1.0), reduced);
    let z = u * u;
    let atan = offset + ((((8.0537445e-2 * z - 1.3877686e-1) * z + 1.9977711e-1) * z - 3.333295e-1) * z * u + u);
    let first_octants = select(atan, PI / 2.0 - atan, steep);
    let half_plane = select(first_octants, PI - first_octants, x < 0.0);
    // copysign(half_plane, y): the sign bit of y on the magnitude.
    return bitcast<f32>((bitcast<u32>(half_plane) & 0x7fffffffu) | (bitcast<u32>(y) & 0x80000000u));
}

// Natural logarithm of a positive normal x: x = m·2^e with m in [√½, √2), then a polynomial
// in m − 1.
fn ln(x: f32) -> f32 {
    let bits = bitcast<u32>(x);
    let exponent = i32((bits >> 23u) & 0xffu) - 126;
    let mantissa = bitcast<f32>((bits & 0x807fffffu) | 0x3f000000u);
    let below = mantissa < 0.70710677;
    let e = select(exponent, exponent - 1, below);
    let m = select(mantissa - 1.0, mantissa + mantissa - 1.0, below);
    let z = m * m;
    let y = ((((((((7.0376836e-2 * m - 1.151461e-1) * m + 1.1676999e-1) * m - 1.2420141e-1) * m + 1.4249323e-1) * m - 1.6668058e-1) * m + 2.0000714e-1) * m - 2.4999994e-1) * m + 3.333333e-1) * m * z;
    let ef = f32(e);
    return m + (y - 2.1219444e-4 * ef - 0.5 * z) + 0.6933594 * ef;
}
