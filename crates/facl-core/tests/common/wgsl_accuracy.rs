//! What WGSL lets a GPU's f32 arithmetic differ by (the WGSL specification, "Floating Point
//! Accuracy"), as error budgets for the GPU path against the CPU path: the agreement tests
//! allow these, not what one driver happens to do.
//!
//! `+`, `−` and `×` are correctly rounded (½ ULP); `x / y` is within 2.5 ULP; `sqrt` is
//! inherited from `1.0 / inverseSqrt(x)` (2 ULP, then a division); and a compiler may contract
//! `a × b + c` into a fused multiply-add, which drops the product's rounding (another ½ ULP per
//! contracted addition). The CPU path rounds every operation correctly, so a difference between
//! the engines is bounded by the GPU's error plus the CPU's.

/// Relative spacing of f32 at 1.0 (2^−23).
pub const ULP: f32 = f32::EPSILON;
/// A correctly rounded `+`, `−` or `×`.
pub const ROUNDED_ULPS: f32 = 0.5;
/// WGSL's `x / y`.
pub const DIVISION_ULPS: f32 = 2.5;
/// WGSL's `sqrt(x)`: `inverseSqrt` (2 ULP), then `1.0 / …` (2.5 ULP).
pub const SQRT_ULPS: f32 = 2.0 + DIVISION_ULPS;
/// An addition the compiler may contract with the product before it.
pub const CONTRACTED_ADD_ULPS: f32 = 2.0 * ROUNDED_ULPS;

/// Largest difference between the engines' membership degree of an input grid whose position
/// `t = (x − lo)·(m − 1)/(hi − lo)` is at most `t_max`: the subtraction, product and division
/// on the GPU against the same, correctly rounded, on the CPU, then `t − floor(t)` (exact).
pub fn degree_error(t_max: f32) -> f32 {
    let gpu = 2.0 * ROUNDED_ULPS + DIVISION_ULPS;
    let cpu = 3.0 * ROUNDED_ULPS;
    (gpu + cpu) * ULP * t_max.max(1.0)
}

/// Largest difference between the engines' firing strength of a rule of `inputs` inputs (a
/// product of `inputs` degrees in [0, 1], each off by at most `degree`): each degree's error,
/// and the products' rounding on both engines.
pub fn strength_error(inputs: usize, degree: f32) -> f32 {
    inputs as f32 * degree + 2.0 * (inputs as f32 - 1.0) * ROUNDED_ULPS * ULP
}

/// Largest difference between the engines' weighted mean `Σ φ_k w_k / Σ φ_k` (the actor's u
/// or the critic's V) of fired rules with strengths `strengths` and values `values`, each
/// strength off by at most `strength`: the strengths' errors moved through the mean, the sums
/// accumulated in another order (the rule-lanes layouts add as a tree) with every addition
/// possibly contracted, and the division.
pub fn weighted_mean_error(strengths: &[f32], values: &[f32], strength: f32) -> f32 {
    let total: f32 = strengths.iter().sum();
    let mean = strengths
        .iter()
        .zip(values)
        .map(|(s, v)| s * v)
        .sum::<f32>()
        / total;
    let through_strengths: f32 = values.iter().map(|v| (v - mean).abs()).sum::<f32>() * strength;
    let magnitude: f32 = strengths
        .iter()
        .zip(values)
        .map(|(s, v)| (s * v).abs())
        .sum();
    let additions = (strengths.len() - 1) as f32;
    // Numerator and denominator, each summed on both engines in its own order.
    let sums = 2.0 * additions * CONTRACTED_ADD_ULPS * ULP * (magnitude + total * mean.abs());
    let division = (DIVISION_ULPS + ROUNDED_ULPS) * ULP * mean.abs();
    (through_strengths + sums) / total + division
}

/// Largest difference between the engines' `a × b + c` whose inputs differ by `da`, `db` and
/// `dc` (the product and the addition rounded, or contracted, on both).
pub fn multiply_add_error(a: f32, b: f32, c: f32, da: f32, db: f32, dc: f32) -> f32 {
    let product = (a * b).abs();
    let result = (a * b + c).abs();
    a.abs() * db
        + b.abs() * da
        + da * db
        + dc
        + 2.0 * ROUNDED_ULPS * ULP * product
        + 2.0 * CONTRACTED_ADD_ULPS * ULP * result
}
