//! The risk of eq. 20 (sign typo fixed) and its union over vehicles (eq. 21).
//!
//! `risk_i(t) = w_ttc exp(-TTC_i² / (2 σ1²)) exp(-(t - t0 - TTC_i)² / (2 σ2²))
//!            + w_mdm exp(-MDM_x,i(t)² / (2 σ3²)) exp(-MDM_y,i(t)² / (2 σ4²))`
//!
//! The paper prints `exp(+TTC²/(2σ1²))`, which grows without bound with TTC; the minus sign is
//! the only reading under which a later collision is less risky and the risk stays in [0, 1].
//! TTC is t_f when the vehicles do not collide within the horizon. With nonnegative weights
//! summing to at most 1, every risk lies in [0, 1]; two boxes overlapping at t0 (TTC = 0,
//! margins 0) give `w_ttc + w_mdm` at t0, which is 1 with the paper's weights.

use crate::config::RiskConfig;
use crate::obb::Margins;

/// The constants of eq. 20, folded for evaluation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RiskWeights {
    /// w_TTC.
    pub weight_ttc: f64,
    /// w_MDM.
    pub weight_mdm: f64,
    /// 1 / (2 σ1²), 1/s².
    pub inv_2s1_sq: f64,
    /// 1 / (2 σ2²), 1/s².
    pub inv_2s2_sq: f64,
    /// 1 / (2 σ3²), 1/m².
    pub inv_2s3_sq: f64,
    /// 1 / (2 σ4²), 1/m².
    pub inv_2s4_sq: f64,
}

impl RiskWeights {
    /// From the configuration's σ and w.
    pub fn new(config: &RiskConfig) -> Self {
        let inv = |s: f64| 1.0 / (2.0 * s * s);
        Self {
            weight_ttc: config.weight_ttc,
            weight_mdm: config.weight_mdm,
            inv_2s1_sq: inv(config.sigma_ttc_s),
            inv_2s2_sq: inv(config.sigma_ttce_s),
            inv_2s3_sq: inv(config.sigma_longitudinal_m),
            inv_2s4_sq: inv(config.sigma_lateral_m),
        }
    }

    /// The temporal factor `w_ttc exp(-TTC²/(2σ1²))` of one vehicle (TTC in s).
    #[inline]
    pub fn ttc_factor(&self, ttc_s: f64) -> f64 {
        self.weight_ttc * exp_neg(-ttc_s * ttc_s * self.inv_2s1_sq)
    }

    /// The time factor `exp(-(t - TTC)²/(2σ2²))` at `t_s` (both in s since t0).
    #[inline]
    pub fn ttce_factor(&self, ttc_s: f64, t_s: f64) -> f64 {
        let dt = t_s - ttc_s;
        exp_neg(-dt * dt * self.inv_2s2_sq)
    }

    /// The spatial term `w_mdm exp(-MDM_x²/(2σ3²)) exp(-MDM_y²/(2σ4²))`.
    #[inline]
    pub fn mdm_term(&self, margins: Margins) -> f64 {
        let (x, y) = (margins.longitudinal_m, margins.lateral_m);
        self.weight_mdm * exp_neg(-(x * x * self.inv_2s3_sq + y * y * self.inv_2s4_sq))
    }

    /// Eq. 20 for one vehicle at `t_s` (s since t0), given its TTC (s) and margins at `t_s`.
    ///
    /// ```
    /// use trajrisk_risk::{RiskConfig, obb::Margins, risk::RiskWeights};
    /// let w = RiskWeights::new(&RiskConfig::default());
    /// let touching = Margins { longitudinal_m: 0.0, lateral_m: 0.0 };
    /// assert!((w.risk(0.0, 0.0, touching) - 1.0).abs() < 1e-15);
    /// ```
    #[inline]
    pub fn risk(&self, ttc_s: f64, t_s: f64, margins: Margins) -> f64 {
        self.ttc_factor(ttc_s) * self.ttce_factor(ttc_s, t_s) + self.mdm_term(margins)
    }
}

/// `e^x` for `x <= 0`, within about 1e-12 relative of `f64::exp` (arguments below -700 are
/// taken as -700, giving about 1e-304).
///
/// The risk map evaluates an exponential per vehicle, time and candidate (about 185k per
/// map). This version has no branch, no table and no libm call, so loops over it vectorise:
/// `x = k ln 2 + r` with `|r| <= ln 2 / 2`, `e^x = 2^k e^r`, `e^r = (e^(r/4))^4` with a
/// degree-7 Taylor polynomial, and `2^k` built from bits.
///
/// ```
/// use trajrisk_risk::risk::exp_neg;
/// assert!((exp_neg(-1.0) - (-1.0f64).exp()).abs() < 1e-13);
/// assert!(exp_neg(-1e6) < 1e-300);
/// ```
#[inline(always)]
pub fn exp_neg(x: f64) -> f64 {
    // Adding 1.5 * 2^52 rounds to an integer k and leaves k in the low mantissa bits.
    const SHIFT: f64 = 6_755_399_441_055_744.0;
    const LN2_HI: f64 = 6.931_471_803_691_238e-1;
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    let x = x.max(-700.0);
    let t = x * std::f64::consts::LOG2_E + SHIFT;
    let k = t - SHIFT;
    let r = (x - k * LN2_HI) - k * LN2_LO;
    // e^r = (e^(r/4))^4 with |r/4| <= ln 2 / 8: Taylor to degree 7 (truncation 8e-14
    // relative, about 3e-13 after the two squarings), by Estrin's scheme for parallelism.
    let q = 0.25 * r;
    let q2 = q * q;
    let q4 = q2 * q2;
    let p01 = 1.0 + q;
    let p23 = 0.5 + q * (1.0 / 6.0);
    let p45 = 1.0 / 24.0 + q * (1.0 / 120.0);
    let p67 = 1.0 / 720.0 + q * (1.0 / 5_040.0);
    let p = (p01 + q2 * p23) + q4 * (p45 + q2 * p67);
    let p2 = p * p;
    let p = p2 * p2;
    // 2^k: the biased exponent k + 1023 shifted into place (the shift drops SHIFT's bits).
    let scale = f64::from_bits(t.to_bits().wrapping_add(1023) << 52);
    p * scale
}

/// Single-precision [`exp_neg`]: `e^x` for `x <= 0` within about 3e-7 relative (arguments
/// below -87 are taken as -87, giving about 1.6e-38), for the vectorised risk loop.
///
/// ```
/// use trajrisk_risk::risk::exp_neg_f32;
/// assert!((exp_neg_f32(-1.0) - (-1.0f32).exp()).abs() < 1e-6);
/// assert_eq!(exp_neg_f32(0.0), 1.0);
/// ```
#[inline(always)]
pub fn exp_neg_f32(x: f32) -> f32 {
    // Adding 1.5 * 2^23 rounds to an integer k and leaves k in the low mantissa bits.
    const SHIFT: f32 = 12_582_912.0;
    // ln 2 split into a part with trailing zero bits (exact products with k) and the rest.
    const LN2_HI: f32 = 0.693_359_4;
    const LN2_LO: f32 = -2.121_944_4e-4;
    let x = x.max(-87.0);
    let t = x * std::f32::consts::LOG2_E + SHIFT;
    let k = t - SHIFT;
    let r = (x - k * LN2_HI) - k * LN2_LO;
    // Taylor to degree 6 on |r| <= ln 2 / 2 (truncation 1.3e-7 relative).
    let r2 = r * r;
    let p = (1.0 + r)
        + r2 * ((0.5 + r * (1.0 / 6.0))
            + r2 * ((1.0 / 24.0 + r * (1.0 / 120.0)) + r2 * (1.0 / 720.0)));
    // 2^k: the biased exponent k + 127 shifted into place (the shift drops SHIFT's bits).
    let scale = f32::from_bits(t.to_bits().wrapping_add(127) << 23);
    p * scale
}

/// [`exp_neg`] applied to every element.
pub fn exp_neg_in_place(xs: &mut [f64]) {
    for x in xs {
        *x = exp_neg(*x);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_neg_matches_libm() {
        let mut worst = 0.0f64;
        for k in 0..=200_000 {
            let x = -(k as f64) * 7e-4 - 1e-9 * (k % 7) as f64;
            let (fast, exact) = (exp_neg(x), x.exp());
            worst = worst.max(((fast - exact) / exact).abs());
        }
        assert!(worst < 1e-12, "worst relative error {worst}");
        assert_eq!(exp_neg(0.0), 1.0);
        assert!(exp_neg(f64::NEG_INFINITY) < 1e-300);
        let mut xs = [-0.5, -3.0, 0.0];
        exp_neg_in_place(&mut xs);
        assert_eq!(xs, [exp_neg(-0.5), exp_neg(-3.0), 1.0]);
        let mut worst = 0.0f64;
        for k in 0..=100_000 {
            let x = -(k as f32) * 8.7e-4;
            let (fast, exact) = (exp_neg_f32(x) as f64, (x as f64).exp());
            worst = worst.max(((fast - exact) / exact).abs());
        }
        assert!(worst < 1e-6, "f32 worst relative error {worst}");
        assert_eq!(exp_neg_f32(0.0), 1.0);
    }

    #[test]
    fn risk_decreases_with_ttc_and_margins() {
        let w = RiskWeights::new(&RiskConfig::default());
        let zero = Margins {
            longitudinal_m: 0.0,
            lateral_m: 0.0,
        };
        let far = Margins {
            longitudinal_m: 100.0,
            lateral_m: 10.0,
        };
        // At the collision instant the temporal factor is at its peak.
        assert!(w.risk(1.0, 1.0, zero) > w.risk(3.0, 3.0, zero));
        assert!(w.risk(3.0, 3.0, zero) > w.risk(3.0, 3.0, far));
        // Paper values: TTC = t_f = 5 s far away gives a small but nonzero temporal risk.
        let r = w.risk(5.0, 5.0, far);
        assert!((r - 0.6 * (-25.0f64 / (2.0 * 2.04 * 2.04)).exp()).abs() < 1e-6);
    }
}
