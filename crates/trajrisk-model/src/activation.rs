//! Element-wise nonlinearities, written so that the compiler vectorises them.
//!
//! `exp` is a polynomial approximation (relative error below 2e-7 on the range the network
//! uses, see the tests): `f32::exp` is a libm call that blocks vectorisation, and the gate
//! nonlinearities are a fifth of an LSTM step. `sigmoid` and `tanh` are built on it.

/// Slope of LeakyReLU for negative inputs (the paper's and CS-LSTM's 0.1).
pub const LEAKY_SLOPE: f32 = 0.1;

/// `e^x` by range reduction to `[-ln2/2, ln2/2]` and a degree-6 polynomial; inputs are clamped
/// to `[-87, 88]` so that the result stays a normal, finite f32.
#[inline(always)]
pub fn fast_exp(x: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    // ln 2 split in a part exact in f32 and a remainder (Cody-Waite).
    const LN2_HI: f32 = 0.693_145_75;
    const LN2_LO: f32 = 1.428_606_8e-6;
    // Adding 1.5 * 2^23 rounds to the nearest integer in the default rounding mode and leaves
    // that integer in the low mantissa bits; unlike `f32::round` (a libm call) and `as i32`
    // (saturating, with a NaN branch) this vectorises.
    const ROUND: f32 = 12_582_912.0;
    let x = x.clamp(-87.0, 88.0);
    let shifted = x * LOG2E + ROUND;
    let n = shifted - ROUND;
    let r = x - n * LN2_HI - n * LN2_LO;
    // Taylor coefficients to degree 6: |r| <= 0.347 gives relative error < 2e-7.
    let p = 1.0
        + r * (1.0
            + r * (0.5
                + r * (1.0 / 6.0 + r * (1.0 / 24.0 + r * (1.0 / 120.0 + r * (1.0 / 720.0))))));
    // n + 127 shifted into the exponent field; n is in [-126, 127] after the clamp.
    let n_int = shifted.to_bits().wrapping_sub(ROUND.to_bits()) as i32;
    let bits = (n_int.wrapping_add(127) as u32) << 23;
    p * f32::from_bits(bits)
}

/// Logistic sigmoid `1 / (1 + e^-x)`.
#[inline(always)]
pub fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + fast_exp(-x))
}

/// Hyperbolic tangent as `2 sigmoid(2x) - 1` (absolute error below 3e-7).
#[inline(always)]
pub fn tanh(x: f32) -> f32 {
    2.0 / (1.0 + fast_exp(-2.0 * x)) - 1.0
}

/// LeakyReLU in place.
pub fn leaky_relu_inplace(x: &mut [f32]) {
    for v in x {
        *v = if *v > 0.0 { *v } else { LEAKY_SLOPE * *v };
    }
}

/// Backward of LeakyReLU: scales `dy` in place by the slope at the *output* `y` (the slope is
/// positive, so the output has the sign of the input).
pub fn leaky_relu_backward_inplace(y: &[f32], dy: &mut [f32]) {
    debug_assert_eq!(y.len(), dy.len());
    for (d, &v) in dy.iter_mut().zip(y) {
        if v <= 0.0 {
            *d *= LEAKY_SLOPE;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_exp_is_accurate_over_the_working_range() {
        let mut worst = 0.0f64;
        let mut x = -80.0f32;
        while x < 80.0 {
            let want = (x as f64).exp();
            let rel = ((fast_exp(x) as f64 - want) / want).abs();
            worst = worst.max(rel);
            x += 0.0137;
        }
        assert!(worst < 3e-7, "worst relative error {worst}");
    }

    #[test]
    fn sigmoid_and_tanh_match_std_and_saturate_without_nan() {
        for i in -2000..2000 {
            let x = i as f32 * 0.01;
            assert!((sigmoid(x) - 1.0 / (1.0 + (-x).exp())).abs() < 3e-7);
            assert!((tanh(x) - x.tanh()).abs() < 4e-7);
        }
        for x in [-1e30f32, -1e4, 1e4, 1e30] {
            assert!(sigmoid(x).is_finite() && tanh(x).is_finite());
            assert!((tanh(x).abs() - 1.0).abs() < 1e-6);
        }
    }
}
