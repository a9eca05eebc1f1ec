//! The risk engine's configuration; `Default` holds the paper's Table IV values for the risk
//! function and the decision over the probability of contact (`configs/paper.toml` has the
//! paper's reading, `decision = "mean_contact"`).

use serde::{Deserialize, Serialize};
use trajrisk_core::VehicleSize;

/// Default of [`RiskConfig::admissible_rise`]; `docs/risk.md` says how it was chosen.
pub const DEFAULT_ADMISSIBLE_RISE: f64 = 0.03;

/// Configuration of [`crate::assess`]. Every field has a default, so a TOML file only needs the
/// fields it changes; unknown fields are errors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RiskConfig {
    /// Lowest candidate longitudinal acceleration a_x, m/s².
    pub accel_min_mps2: f64,
    /// Highest candidate longitudinal acceleration a_x, m/s².
    pub accel_max_mps2: f64,
    /// Step of the a_x grid, m/s² (the grid always contains both ends).
    pub accel_step_mps2: f64,
    /// |a_x| up to this counts as "constant speed"; above it "accelerate" or "decelerate", m/s².
    pub constant_speed_threshold_mps2: f64,
    /// Lane centres used when a scene does not list its own, m (Table IV: two carriageways of
    /// two lanes).
    pub lanes_y_m: Vec<f64>,
    /// A lane centre farther than this from the ego's lane is not an adjacent lane (it belongs
    /// to the other carriageway), m.
    pub max_lane_change_m: f64,
    /// Step of the time grid of the risk maps, s.
    pub time_step_s: f64,
    /// TTC resolution: a reported contact time is at most this late, s.
    pub ttc_tolerance_s: f64,
    /// Boxes closer than this count as touching, so that rounding cannot hide a contact, m.
    pub contact_tolerance_m: f64,
    /// Below this speed a vehicle's heading is held at its last value, m/s.
    pub heading_hold_speed_mps: f64,
    /// Box size of any vehicle whose size the scene omits (Table IV), m.
    pub default_size: VehicleSize,
    /// σ1: spread of the TTC term over TTC, s.
    pub sigma_ttc_s: f64,
    /// σ2: spread of the TTC term over the time to the closest encounter, s.
    pub sigma_ttce_s: f64,
    /// σ3: spread of the spatial term over the longitudinal margin, m.
    pub sigma_longitudinal_m: f64,
    /// σ4: spread of the spatial term over the lateral margin, m.
    pub sigma_lateral_m: f64,
    /// w_TTC: weight of the temporal term (dimensionless).
    pub weight_ttc: f64,
    /// w_MDM: weight of the spatial term (dimensionless; w_TTC + w_MDM ≤ 1 keeps risk in [0, 1]).
    pub weight_mdm: f64,
    /// When no candidate is admissible, candidates whose first contacts are equally late
    /// (within `ttc_tolerance_s`) and whose maximum risks are within this of each other are
    /// tied, and the tie is broken towards the least change (dimensionless).
    pub tie_tolerance: f64,
    /// The temporal term of a pair whose boxes do not touch within the horizon: `"none"` (no
    /// temporal term, the default) or `"horizon"` (eq. 17 read literally: TTC = t_f, which
    /// gives every such pair a bump of w_TTC exp(-t_f²/(2σ1²)) peaking at t_f, however far
    /// away the vehicle is).
    pub no_contact_ttc: NoContactTtc,
    /// The risk criterion's tolerance: a candidate's criterion value (`risk_criterion`) may be
    /// at most this above the lowest among the candidates otherwise admissible
    /// (dimensionless, in [0, 1]; see [`crate::decision`]).
    pub admissible_rise: f64,
    /// The decision rule: `"collision_probability"` (the default: admissible only with a
    /// probability of contact of at most `max_collision_probability`) or `"mean_contact"`
    /// (contacts under the prediction alone, with the peak criterion).
    pub decision: DecisionRule,
    /// Highest probability of contact within the horizon an admissible candidate may have
    /// (in [0, 1]).
    pub max_collision_probability: f64,
    /// What `admissible_rise` compares under the probability rule: `"rise"` (max_t Risk(t) -
    /// Risk(t0), the default), `"peak"` (max_t Risk(t)), `"mean"` (the union risk averaged
    /// over the horizon) or `"none"`.
    pub risk_criterion: RiskCriterion,
    /// When no candidate is admissible under the probability rule: the candidates within this
    /// of the lowest probability of contact are pooled, and of them the one with the lowest
    /// probability of the contacts it is answerable for (`fallback_ranking`) is taken; 0 takes
    /// the lowest probability alone (in [0, 1]).
    pub fallback_probability_margin: f64,
    /// Which contacts a candidate answers for in the fallback's pool: `"lane"` (the default:
    /// keeping the lane, those with the vehicles ahead of the ego; changing lanes, all of
    /// them, since the followers in the target lane are the lane changer's to yield to) or
    /// `"ahead"` (the vehicles ahead, whatever the candidate).
    pub fallback_ranking: FallbackRanking,
    /// In the fallback's pool, the candidates whose probability of the contacts they answer for
    /// is within this of the lowest are tied, and the lowest probability of contact decides
    /// between them (in [0, 1]; 0: `tie_tolerance`). Draws resolve a probability to about one
    /// draw's weight per vehicle (0.01 at K = 100): closer values are not told apart, and
    /// ranking by them alone picks the harder braking a follower then runs into. The default,
    /// 0.02, is two such draws.
    pub fallback_answerable_tolerance: f64,
}

/// Which contacts rank the fallback's pool (see [`RiskConfig::fallback_ranking`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum FallbackRanking {
    /// Keeping the lane answers for the vehicles ahead, changing lanes for every vehicle.
    #[default]
    Lane,
    /// Every candidate answers for the vehicles ahead of the ego.
    Ahead,
}

/// Default of [`RiskConfig::fallback_answerable_tolerance`].
pub const DEFAULT_FALLBACK_ANSWERABLE_TOLERANCE: f64 = 0.02;

/// Default of [`RiskConfig::fallback_probability_margin`].
pub const DEFAULT_FALLBACK_PROBABILITY_MARGIN: f64 = 0.2;

/// Default of [`RiskConfig::max_collision_probability`].
pub const DEFAULT_MAX_COLLISION_PROBABILITY: f64 = 0.01;

/// How the decision admits candidates (see [`crate::decision`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum DecisionRule {
    /// The probability of contact decides, over modes and draws.
    #[default]
    CollisionProbability,
    /// Contacts under the prediction alone, with the peak criterion.
    MeanContact,
}

/// The risk criterion of the probability rule (see [`crate::decision`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum RiskCriterion {
    /// How far the union risk rises above Risk(t0): max_t Risk(t) - Risk(t0).
    #[default]
    Rise,
    /// The peak of the union risk over the horizon (the paper's reading).
    Peak,
    /// The union risk averaged over the time grid.
    Mean,
    /// No risk criterion.
    None,
}

impl RiskCriterion {
    /// Its name in a configuration.
    pub fn name(self) -> &'static str {
        match self {
            Self::Mean => "mean",
            Self::Peak => "peak",
            Self::Rise => "rise",
            Self::None => "no",
        }
    }
}

/// What eq. 17's TTC is for a pair that does not touch within the horizon.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum NoContactTtc {
    /// No temporal term: only a contact makes the risk's temporal part.
    #[default]
    None,
    /// TTC = t_f (the paper's literal eq. 17).
    Horizon,
}

impl Default for RiskConfig {
    fn default() -> Self {
        Self {
            accel_min_mps2: -5.0,
            accel_max_mps2: 5.0,
            accel_step_mps2: 0.1,
            constant_speed_threshold_mps2: 0.5,
            lanes_y_m: vec![2.0, 6.0, 14.4, 18.4],
            max_lane_change_m: 6.0,
            time_step_s: 0.1,
            ttc_tolerance_s: 1e-3,
            contact_tolerance_m: 1e-6,
            heading_hold_speed_mps: 0.5,
            default_size: VehicleSize::default(),
            sigma_ttc_s: 2.04,
            sigma_ttce_s: 2.04,
            sigma_longitudinal_m: 45.0,
            sigma_lateral_m: 1.6,
            weight_ttc: 0.6,
            weight_mdm: 0.4,
            tie_tolerance: 1e-3,
            no_contact_ttc: NoContactTtc::None,
            admissible_rise: DEFAULT_ADMISSIBLE_RISE,
            decision: DecisionRule::default(),
            max_collision_probability: DEFAULT_MAX_COLLISION_PROBABILITY,
            risk_criterion: RiskCriterion::default(),
            fallback_probability_margin: DEFAULT_FALLBACK_PROBABILITY_MARGIN,
            fallback_ranking: FallbackRanking::default(),
            fallback_answerable_tolerance: DEFAULT_FALLBACK_ANSWERABLE_TOLERANCE,
        }
    }
}

/// A configuration value out of its range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// A value must be finite and strictly positive.
    #[error("{field} must be a positive finite number, got {value}")]
    NotPositive { field: &'static str, value: f64 },
    /// A value must be finite and not negative.
    #[error("{field} must be a finite number >= 0, got {value}")]
    Negative { field: &'static str, value: f64 },
    /// The acceleration range is empty or not finite.
    #[error("accel_min_mps2 ({min}) must be finite and <= accel_max_mps2 ({max})")]
    AccelRange { min: f64, max: f64 },
    /// A value must lie in a closed interval.
    #[error("{field} must be a finite number in [{min}, {max}], got {value}")]
    OutOfRange {
        field: &'static str,
        value: f64,
        min: f64,
        max: f64,
    },
    /// The weights would let a risk exceed 1.
    #[error("weight_ttc + weight_mdm must be <= 1, got {sum}")]
    WeightSum { sum: f64 },
    /// The default lanes are empty or not finite.
    #[error("lanes_y_m must list finite lane centres, got {lanes:?}")]
    Lanes { lanes: Vec<f64> },
    /// A grid of the assessment would be larger than its limit (its keys named first).
    #[error("{keys} give {size} {what}, more than the limit {limit} ({constant})")]
    GridTooLarge {
        keys: &'static str,
        what: &'static str,
        size: f64,
        limit: usize,
        constant: &'static str,
    },
}

/// Most a_x values of the candidate grid (`accel_min_mps2` to `accel_max_mps2` in steps of
/// `accel_step_mps2`; the default has 101). Each a_x value makes up to three candidates (keep,
/// left, right), each a track sampled on the whole time grid.
pub const MAX_ACCEL_VALUES: usize = 2_001;

/// Most steps of the time grid over the longest horizon a scene may have
/// (`trajrisk_core::scene::MAX_HORIZON_S`, 60 s): `time_step_s` at least 6 ms (the default
/// 0.1 s gives 600; the paper's 5 s horizon 50).
pub const MAX_TIME_STEPS: usize = 10_000;

impl RiskConfig {
    /// Refuses grids beyond [`MAX_ACCEL_VALUES`] and [`MAX_TIME_STEPS`], so that a tiny
    /// `accel_step_mps2` or `time_step_s` is an error naming it rather than an assessment
    /// that never ends (each candidate's track and each pair pass is as long as the time
    /// grid, and there are up to three candidates per a_x value).
    fn check_grid_sizes(&self) -> Result<(), ConfigError> {
        let span = self.accel_max_mps2 - self.accel_min_mps2;
        let values = (span / self.accel_step_mps2 - 1e-9).ceil().max(0.0) + 1.0;
        if values.is_nan() || values > MAX_ACCEL_VALUES as f64 {
            return Err(ConfigError::GridTooLarge {
                keys: "accel_step_mps2 (with accel_min_mps2, accel_max_mps2)",
                what: "a_x values",
                size: values,
                limit: MAX_ACCEL_VALUES,
                constant: "MAX_ACCEL_VALUES",
            });
        }
        let steps = (trajrisk_core::scene::MAX_HORIZON_S / self.time_step_s).ceil();
        if steps.is_nan() || steps > MAX_TIME_STEPS as f64 {
            return Err(ConfigError::GridTooLarge {
                keys: "time_step_s",
                what: "time steps over the longest scene horizon (60 s)",
                size: steps,
                limit: MAX_TIME_STEPS,
                constant: "MAX_TIME_STEPS",
            });
        }
        Ok(())
    }
}

impl RiskConfig {
    /// Checks every range; the first problem found is returned.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let positive = [
            ("accel_step_mps2", self.accel_step_mps2),
            ("time_step_s", self.time_step_s),
            ("ttc_tolerance_s", self.ttc_tolerance_s),
            ("contact_tolerance_m", self.contact_tolerance_m),
            ("default_size.length_m", self.default_size.length_m),
            ("default_size.width_m", self.default_size.width_m),
            ("sigma_ttc_s", self.sigma_ttc_s),
            ("sigma_ttce_s", self.sigma_ttce_s),
            ("sigma_longitudinal_m", self.sigma_longitudinal_m),
            ("sigma_lateral_m", self.sigma_lateral_m),
        ];
        for (field, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(ConfigError::NotPositive { field, value });
            }
        }
        let non_negative = [
            (
                "constant_speed_threshold_mps2",
                self.constant_speed_threshold_mps2,
            ),
            ("max_lane_change_m", self.max_lane_change_m),
            ("heading_hold_speed_mps", self.heading_hold_speed_mps),
            ("weight_ttc", self.weight_ttc),
            ("weight_mdm", self.weight_mdm),
            ("tie_tolerance", self.tie_tolerance),
        ];
        for (field, value) in non_negative {
            if !(value.is_finite() && value >= 0.0) {
                return Err(ConfigError::Negative { field, value });
            }
        }
        for (field, value) in [
            ("admissible_rise", self.admissible_rise),
            ("max_collision_probability", self.max_collision_probability),
            (
                "fallback_probability_margin",
                self.fallback_probability_margin,
            ),
            (
                "fallback_answerable_tolerance",
                self.fallback_answerable_tolerance,
            ),
        ] {
            if !(value.is_finite() && (0.0..=1.0).contains(&value)) {
                return Err(ConfigError::OutOfRange {
                    field,
                    value,
                    min: 0.0,
                    max: 1.0,
                });
            }
        }
        let (min, max) = (self.accel_min_mps2, self.accel_max_mps2);
        if !(min.is_finite() && max.is_finite() && min <= max) {
            return Err(ConfigError::AccelRange { min, max });
        }
        let sum = self.weight_ttc + self.weight_mdm;
        if sum > 1.0 + 1e-12 {
            return Err(ConfigError::WeightSum { sum });
        }
        if self.lanes_y_m.is_empty() || self.lanes_y_m.iter().any(|y| !y.is_finite()) {
            return Err(ConfigError::Lanes {
                lanes: self.lanes_y_m.clone(),
            });
        }
        self.check_grid_sizes()
    }

    /// The a_x grid: `accel_min_mps2` to `accel_max_mps2` in (about) `accel_step_mps2` steps,
    /// both ends included; spaced evenly so that 0 is hit exactly on the default grid. Values
    /// are rounded to 1e-9 m/s², so that they are the decimals a user reads (-4.9, not
    /// -4.8999999999999995) wherever they are printed.
    pub fn accel_grid_mps2(&self) -> Vec<f64> {
        let span = self.accel_max_mps2 - self.accel_min_mps2;
        let n = (span / self.accel_step_mps2 - 1e-9).ceil().max(0.0) as usize;
        if n == 0 {
            return vec![self.accel_min_mps2];
        }
        (0..=n)
            .map(|k| {
                let a = self.accel_min_mps2 + span * k as f64 / n as f64;
                (a * 1e9).round() / 1e9
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_table_iv_and_valid() {
        let c = RiskConfig::default();
        assert_eq!(c.validate(), Ok(()));
        assert_eq!(c.lanes_y_m, vec![2.0, 6.0, 14.4, 18.4]);
        assert_eq!((c.sigma_ttc_s, c.sigma_ttce_s), (2.04, 2.04));
        assert_eq!((c.sigma_longitudinal_m, c.sigma_lateral_m), (45.0, 1.6));
        assert_eq!((c.weight_ttc, c.weight_mdm), (0.6, 0.4));
        let grid = c.accel_grid_mps2();
        assert_eq!(grid.len(), 101);
        assert_eq!(grid[0], -5.0);
        assert_eq!(grid[50], 0.0);
        assert_eq!(grid[100], 5.0);
        // Every value is the double nearest to its one-decimal reading.
        for (k, a) in grid.iter().enumerate() {
            let reading: f64 = format!("{:.1}", -5.0 + 0.1 * k as f64).parse().unwrap();
            assert_eq!(*a, reading, "{k}");
        }
    }

    /// A grid beyond its limit is refused naming its key; the largest allowed passes. The
    /// counts are worked out by hand: [-5, 5] in 0.005 steps is 2001 values, in 0.004 steps
    /// 2501; 60 s in 0.006 s steps is 10 000 steps, in 0.005 s steps 12 000.
    #[test]
    fn grids_beyond_their_limits_are_refused_by_key() {
        let at = |accel_step_mps2, time_step_s| RiskConfig {
            accel_step_mps2,
            time_step_s,
            ..RiskConfig::default()
        };
        assert_eq!(at(0.005, 0.006).validate(), Ok(()));
        let e = at(0.004, 0.1).validate().unwrap_err();
        assert!(
            matches!(e, ConfigError::GridTooLarge { size, .. } if size == 2501.0),
            "{e}"
        );
        assert!(e.to_string().starts_with("accel_step_mps2 "), "{e}");
        let e = at(0.1, 0.005).validate().unwrap_err();
        assert!(
            matches!(e, ConfigError::GridTooLarge { size, .. } if size == 12000.0),
            "{e}"
        );
        assert!(e.to_string().starts_with("time_step_s "), "{e}");
        // Tiny steps that would overflow any count are refused the same way.
        assert!(matches!(
            at(1e-300, 0.1).validate(),
            Err(ConfigError::GridTooLarge { .. })
        ));
        assert!(matches!(
            at(0.1, 1e-300).validate(),
            Err(ConfigError::GridTooLarge { .. })
        ));
    }

    #[test]
    fn invalid_values_are_named() {
        let c = RiskConfig {
            sigma_lateral_m: 0.0,
            ..RiskConfig::default()
        };
        assert_eq!(
            c.validate(),
            Err(ConfigError::NotPositive {
                field: "sigma_lateral_m",
                value: 0.0
            })
        );
        let c = RiskConfig {
            weight_ttc: 0.7,
            ..RiskConfig::default()
        };
        assert!(matches!(c.validate(), Err(ConfigError::WeightSum { .. })));
        let c = RiskConfig {
            accel_min_mps2: 1.0,
            accel_max_mps2: -1.0,
            ..RiskConfig::default()
        };
        assert!(matches!(c.validate(), Err(ConfigError::AccelRange { .. })));
        for rise in [f64::NAN, -0.01, 1.5, f64::INFINITY] {
            let c = RiskConfig {
                admissible_rise: rise,
                ..RiskConfig::default()
            };
            let err = c.validate().unwrap_err().to_string();
            assert!(err.starts_with("admissible_rise must be"), "{err}");
        }
        for tied in [f64::NAN, -0.01, 1.5] {
            let c = RiskConfig {
                fallback_answerable_tolerance: tied,
                ..RiskConfig::default()
            };
            let err = c.validate().unwrap_err().to_string();
            assert!(
                err.starts_with("fallback_answerable_tolerance must be"),
                "{err}"
            );
        }
    }

    #[test]
    fn new_keys_parse_and_unknown_values_are_refused() {
        let c: RiskConfig =
            toml::from_str("no_contact_ttc = \"horizon\"\nadmissible_rise = 0.1\n").unwrap();
        assert_eq!(c.no_contact_ttc, NoContactTtc::Horizon);
        assert_eq!(c.admissible_rise, 0.1);
        let err = toml::from_str::<RiskConfig>("no_contact_ttc = \"never\"\n")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("no_contact_ttc") || err.contains("unknown variant"),
            "{err}"
        );
        assert!(err.contains("none") && err.contains("horizon"), "{err}");
        let err = toml::from_str::<RiskConfig>("admissible_raise = 0.1\n")
            .unwrap_err()
            .to_string();
        assert!(err.contains("admissible_raise"), "{err}");
    }
}
