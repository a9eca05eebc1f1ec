//! A traffic scene for collision-risk assessment: the ego vehicle, the other vehicles and
//! (optionally) their predicted positions, in the road frame of [`crate::frame`].
//!
//! This is the JSON scene schema of `trajrisk risk`; any predictor can produce it. Example:
//!
//! ```json
//! { "horizon_s": 5.0, "step_s": 0.2, "lanes_y_m": [2.0, 6.0],
//!   "ego":    { "x_m": 0, "y_m": 2, "vx_mps": 30, "vy_mps": 0, "ax_mps2": 0, "ay_mps2": 0,
//!               "length_m": 5.21, "width_m": 2.04 },
//!   "others": [ { "id": 7, "x_m": 40, "y_m": 2, "vx_mps": 20, "vy_mps": 0, "ax_mps2": 0,
//!                 "ay_mps2": 0, "length_m": 5.21, "width_m": 2.04,
//!                 "predicted": [[44.0, 2.0], [48.0, 2.0]] } ] }
//! ```
//!
//! Times are relative to the scene's current instant t0. `predicted[k]` is the position at
//! `t0 + (k + 1) * step_s`, so a vehicle with predictions has exactly `horizon_s / step_s` points.
//!
//! A multimodal predictor gives `modes` instead of `predicted`: each mode a probability (> 0,
//! the modes' summing to 1 within 1e-6), a path of `horizon_s / step_s` points and, optionally,
//! per point the law around it, `[sigma_x_m, sigma_y_m, rho]` (a bivariate Gaussian) or
//! `[sigma_x_m, sigma_y_m, rho, dof]` (a bivariate Student t with `dof` degrees of freedom on
//! those scales):
//!
//! ```json
//! "modes": [ { "probability": 0.7, "predicted": [[44.0, 3.0], [48.0, 4.0]],
//!              "covariance": [[0.1, 0.05, 0.0], [0.2, 0.1, 0.0, 3.0]] },
//!            { "probability": 0.3, "predicted": [[44.0, 6.0], [48.0, 6.0]] } ]
//! ```
//! `lanes_y_m`, `length_m` and `width_m` may be omitted; the consumer then uses its configured
//! defaults (the paper's lane centres and its 5.21 m x 2.04 m car). Unknown fields are errors.

use serde::{Deserialize, Serialize};

use crate::prediction::{Gaussian2, Prediction};
use crate::state::{VehicleSize, VehicleState};

mod wire;

/// The names of the 11 lane-adjacency slots around a vehicle (the paper's social tensor, in
/// storage order): own lane ahead, second ahead, behind; left lane ahead, second ahead,
/// alongside, behind; the same on the right.
pub const CONTEXT_SLOTS: [&str; 11] = [
    "ef", "eff", "eb", "lf", "lff", "la", "lb", "rf", "rff", "ra", "rb",
];

/// Relative tolerance when checking that `horizon_s` is a whole number of `step_s` steps.
const STEP_TOLERANCE: f64 = 1e-6;

/// A scene that fails [`Scene::validate`]; `field` is the JSON path of the offending value,
/// e.g. `others[2].predicted[4][0]`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SceneError {
    /// A number is NaN or infinite.
    #[error("{field} must be a finite number, got {value}")]
    NotFinite { field: String, value: f64 },
    /// A duration or size is zero or negative.
    #[error("{field} must be positive, got {value}")]
    NotPositive { field: String, value: f64 },
    /// The horizon is not a whole number of prediction steps.
    #[error("horizon_s ({horizon_s} s) must be a whole number of step_s ({step_s} s) steps")]
    HorizonNotMultiple { horizon_s: f64, step_s: f64 },
    /// A vehicle's modes are malformed: an empty list, a probability that is not positive, or
    /// probabilities that do not sum to 1, both `predicted` and `modes`, a bad covariance.
    #[error("{field}: {reason}")]
    Modes { field: String, reason: String },
    /// A vehicle's prediction does not have one point per step of the horizon.
    #[error("{field} has {got} points, expected {expected} (horizon_s / step_s)")]
    PredictedCount {
        field: String,
        expected: usize,
        got: usize,
    },
    /// `lanes_y_m` is present but empty.
    #[error("lanes_y_m must list at least one lane centre when present")]
    NoLanes,
    /// A slot name that is not one of [`CONTEXT_SLOTS`], or a slot used twice.
    #[error(
        "{field} = {slot:?} is not a free slot name (one of {CONTEXT_SLOTS:?}, each used once)"
    )]
    Slot { field: String, slot: String },
    /// Two vehicles share an id.
    #[error("{field} = {id} is already used by another vehicle")]
    DuplicateId { field: String, id: u64 },
    /// A count or duration beyond what an assessment can be asked to do.
    #[error("{field} = {value} is beyond the limit of {limit}")]
    TooLarge {
        field: String,
        value: f64,
        limit: f64,
    },
}

/// Most other vehicles a scene may hold: a highway scene within sensor range has tens; the
/// risk engine's cost is linear in them (every candidate against every vehicle), so a scene of
/// 10^5 is refused with this limit named rather than run for minutes.
pub const MAX_SCENE_VEHICLES: usize = 10_000;
/// Longest assessment horizon, s (the paper's is 5 s; the engine's time grid grows with it).
pub const MAX_HORIZON_S: f64 = 60.0;
/// Most prediction steps (`horizon_s / step_s`) a scene may hold.
pub const MAX_SCENE_STEPS: usize = 10_000;

/// The ego vehicle (the automated vehicle whose candidates are assessed) at t0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(from = "wire::Ego", into = "wire::Ego")]
pub struct SceneEgo {
    /// Kinematic state of the box centre at t0.
    pub state: VehicleState,
    /// Box length along the heading, m (> 0); the consumer's default when absent.
    pub length_m: Option<f64>,
    /// Box width across the heading, m (> 0); the consumer's default when absent.
    pub width_m: Option<f64>,
}

/// Another vehicle at t0, with its predicted positions when a predictor supplied them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(from = "wire::Vehicle", into = "wire::Vehicle")]
pub struct SceneVehicle {
    /// Identifier, unique within the scene (e.g. the dataset's track id).
    pub id: u64,
    /// Kinematic state of the box centre at t0.
    pub state: VehicleState,
    /// Box length along the heading, m (> 0); the consumer's default when absent.
    pub length_m: Option<f64>,
    /// Box width across the heading, m (> 0); the consumer's default when absent.
    pub width_m: Option<f64>,
    /// The lane-adjacency slot the vehicle occupies around the ego at t0 (one of
    /// [`CONTEXT_SLOTS`]: the paper's local traffic context), when the scene's producer knows
    /// it; a risk engine always counts such a vehicle, and may leave out others that cannot
    /// reach the ego.
    pub slot: Option<String>,
    /// Predicted centre positions `[x_m, y_m]` at `t0 + step_s, t0 + 2 step_s, ..., t0 +
    /// horizon_s` (for example the means of a [`crate::Prediction`]); absent means "no
    /// prediction".
    pub predicted: Option<Vec<[f64; 2]>>,
    /// Manoeuvre modes of a multimodal predictor (exclusive with `predicted`): each with its
    /// probability, its path and optionally its per-step law; absent means "no modes".
    pub modes: Option<Vec<SceneMode>>,
}

/// Tolerance on the sum of a vehicle's mode probabilities.
pub const MODE_PROBABILITY_TOLERANCE: f64 = 1e-6;

/// One manoeuvre mode of another vehicle: how likely it is, where it goes and how sure.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneMode {
    /// Probability of the mode, in (0, 1]; a vehicle's modes sum to 1.
    pub probability: f64,
    /// Predicted centre positions `[x_m, y_m]` at `t0 + step_s, ..., t0 + horizon_s`.
    pub predicted: Vec<[f64; 2]>,
    /// Per point, `[sigma_x_m, sigma_y_m, rho]` or `[sigma_x_m, sigma_y_m, rho, dof]` (a
    /// Student t's degrees of freedom, >= 1); absent: the path is taken as certain.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub covariance: Option<Vec<Vec<f64>>>,
}

/// A scene: the ego vehicle, the other vehicles and the horizon to assess.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Assessment horizon t_f, s (> 0).
    pub horizon_s: f64,
    /// Step between predicted positions, s (> 0; `horizon_s` is a whole number of steps). Files
    /// may spell it `dt_s`, the name it had before the step was called `step_s` everywhere.
    #[serde(alias = "dt_s")]
    pub step_s: f64,
    /// Lateral positions of the lane centres of the ego's carriageway, m; the consumer's
    /// default lanes when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lanes_y_m: Option<Vec<f64>>,
    /// The ego vehicle.
    pub ego: SceneEgo,
    /// The other vehicles (may be empty).
    #[serde(default)]
    pub others: Vec<SceneVehicle>,
}

impl SceneEgo {
    /// The box size, with `default` filling in what the scene leaves out.
    pub fn size_or(&self, default: VehicleSize) -> VehicleSize {
        VehicleSize {
            length_m: self.length_m.unwrap_or(default.length_m),
            width_m: self.width_m.unwrap_or(default.width_m),
        }
    }
}

impl SceneVehicle {
    /// The box size, with `default` filling in what the scene leaves out.
    pub fn size_or(&self, default: VehicleSize) -> VehicleSize {
        VehicleSize {
            length_m: self.length_m.unwrap_or(default.length_m),
            width_m: self.width_m.unwrap_or(default.width_m),
        }
    }
}

impl SceneMode {
    /// A mode with `prediction`'s means as its path and its per-step laws as its covariance.
    pub fn from_prediction(probability: f64, prediction: &Prediction) -> Self {
        let covariance = prediction
            .steps
            .iter()
            .enumerate()
            .map(|(k, g)| {
                let mut c = vec![g.sigma_x_m, g.sigma_y_m, g.rho];
                if let Some(&dof) = prediction.dof.get(k)
                    && dof.is_finite()
                {
                    c.push(dof);
                }
                c
            })
            .collect();
        Self {
            probability,
            predicted: prediction.means_m(),
            covariance: Some(covariance),
        }
    }

    /// The mode's per-step law around its path (steps `step_s` apart), `None` without a
    /// covariance (a certain path). Meaningful once the scene is validated.
    pub fn law(&self, step_s: f64) -> Option<Prediction> {
        let cov = self.covariance.as_ref()?;
        let steps = self
            .predicted
            .iter()
            .zip(cov)
            .map(|(p, c)| Gaussian2 {
                mu_x_m: p[0],
                mu_y_m: p[1],
                sigma_x_m: c.first().copied().unwrap_or(0.0),
                sigma_y_m: c.get(1).copied().unwrap_or(0.0),
                rho: c.get(2).copied().unwrap_or(0.0),
            })
            .collect();
        let has_t = cov.iter().any(|c| c.get(3).is_some_and(|d| d.is_finite()));
        let dof = if has_t {
            cov.iter()
                .map(|c| c.get(3).copied().unwrap_or(f64::INFINITY))
                .collect()
        } else {
            Vec::new()
        };
        Some(Prediction { step_s, steps, dof })
    }
}

impl SceneVehicle {
    /// The most probable predicted path: the mode of highest probability (the first of equal
    /// ones), else `predicted`; `None` without a prediction.
    pub fn most_probable_path(&self) -> Option<&[[f64; 2]]> {
        match &self.modes {
            Some(modes) => modes
                .iter()
                .fold(None::<&SceneMode>, |best, m| match best {
                    Some(b) if b.probability >= m.probability => Some(b),
                    _ => Some(m),
                })
                .map(|m| m.predicted.as_slice()),
            None => self.predicted.as_deref(),
        }
    }

    /// Whether the vehicle has more than one mode.
    pub fn is_multimodal(&self) -> bool {
        self.modes.as_ref().is_some_and(|m| m.len() > 1)
    }
}

impl Scene {
    /// Number of prediction steps, `horizon_s / step_s` (meaningful once validated).
    pub fn n_steps(&self) -> usize {
        (self.horizon_s / self.step_s).round() as usize
    }

    /// Checks every number and count; the first problem found is returned, naming its field.
    pub fn validate(&self) -> Result<(), SceneError> {
        positive(|| "horizon_s".to_owned(), self.horizon_s)?;
        positive(|| "step_s".to_owned(), self.step_s)?;
        let too_large = |field: &str, value: f64, limit: f64| {
            if value > limit {
                Err(SceneError::TooLarge {
                    field: field.to_owned(),
                    value,
                    limit,
                })
            } else {
                Ok(())
            }
        };
        too_large("horizon_s", self.horizon_s, MAX_HORIZON_S)?;
        too_large(
            "others (count)",
            self.others.len() as f64,
            MAX_SCENE_VEHICLES as f64,
        )?;
        let steps = self.horizon_s / self.step_s;
        too_large("horizon_s / step_s", steps, MAX_SCENE_STEPS as f64)?;
        if (steps - steps.round()).abs() > STEP_TOLERANCE * steps.max(1.0) || steps.round() < 1.0 {
            return Err(SceneError::HorizonNotMultiple {
                horizon_s: self.horizon_s,
                step_s: self.step_s,
            });
        }
        if let Some(lanes) = &self.lanes_y_m {
            if lanes.is_empty() {
                return Err(SceneError::NoLanes);
            }
            for (k, &y) in lanes.iter().enumerate() {
                finite(|| format!("lanes_y_m[{k}]"), y)?;
            }
        }
        let ego = &self.ego;
        check_state("ego", &ego.state)?;
        check_size("ego", ego.length_m, ego.width_m)?;
        let n_steps = self.n_steps();
        let mut ids = std::collections::HashSet::with_capacity(self.others.len());
        let mut slots = std::collections::HashSet::new();
        for (i, other) in self.others.iter().enumerate() {
            let prefix = format!("others[{i}]");
            if !ids.insert(other.id) {
                return Err(SceneError::DuplicateId {
                    field: format!("{prefix}.id"),
                    id: other.id,
                });
            }
            if let Some(slot) = &other.slot
                && (!CONTEXT_SLOTS.contains(&slot.as_str()) || !slots.insert(slot.as_str()))
            {
                return Err(SceneError::Slot {
                    field: format!("{prefix}.slot"),
                    slot: slot.clone(),
                });
            }
            check_state(&prefix, &other.state)?;
            check_size(&prefix, other.length_m, other.width_m)?;
            if let Some(points) = &other.predicted {
                check_path(|| format!("{prefix}.predicted"), points, n_steps)?;
            }
            if let Some(modes) = &other.modes {
                check_modes(&prefix, other.predicted.is_some(), modes, n_steps)?;
            }
        }
        Ok(())
    }
}

/// Validation runs on every assessment: a field's name (`field`) is only built for an error.
fn check_path(
    field: impl Fn() -> String,
    points: &[[f64; 2]],
    n_steps: usize,
) -> Result<(), SceneError> {
    if points.len() != n_steps {
        return Err(SceneError::PredictedCount {
            field: field(),
            expected: n_steps,
            got: points.len(),
        });
    }
    for (k, p) in points.iter().enumerate() {
        finite(|| format!("{}[{k}][0]", field()), p[0])?;
        finite(|| format!("{}[{k}][1]", field()), p[1])?;
    }
    Ok(())
}

fn check_modes(
    prefix: &str,
    has_predicted: bool,
    modes: &[SceneMode],
    n_steps: usize,
) -> Result<(), SceneError> {
    let error = |field: String, reason: String| Err(SceneError::Modes { field, reason });
    if has_predicted {
        return error(
            format!("{prefix}.modes"),
            "a vehicle has either `predicted` or `modes`, not both".to_owned(),
        );
    }
    if modes.is_empty() {
        return error(
            format!("{prefix}.modes"),
            "the list is empty (omit `modes` for a vehicle without a prediction)".to_owned(),
        );
    }
    let mut sum = 0.0;
    for (m, mode) in modes.iter().enumerate() {
        let field = || format!("{prefix}.modes[{m}]");
        let p = mode.probability;
        if !(p.is_finite() && p > 0.0 && p <= 1.0 + MODE_PROBABILITY_TOLERANCE) {
            return error(
                format!("{}.probability", field()),
                format!("must be in (0, 1], got {p}"),
            );
        }
        sum += p;
        check_path(
            || format!("{}.predicted", field()),
            &mode.predicted,
            n_steps,
        )?;
        if let Some(cov) = &mode.covariance {
            if cov.len() != n_steps {
                return Err(SceneError::PredictedCount {
                    field: format!("{}.covariance", field()),
                    expected: n_steps,
                    got: cov.len(),
                });
            }
            for (k, c) in cov.iter().enumerate() {
                let f = || format!("{}.covariance[{k}]", field());
                if !(c.len() == 3 || c.len() == 4) {
                    return error(
                        f(),
                        format!(
                            "has {} values, expected [sigma_x_m, sigma_y_m, rho] or with a fourth, dof",
                            c.len()
                        ),
                    );
                }
                positive(|| format!("{}[0]", f()), c[0])?;
                positive(|| format!("{}[1]", f()), c[1])?;
                finite(|| format!("{}[2]", f()), c[2])?;
                if c[2].abs() >= 1.0 {
                    return error(
                        format!("{}[2]", f()),
                        format!("rho must be in (-1, 1), got {}", c[2]),
                    );
                }
                if let Some(&dof) = c.get(3)
                    && (dof.is_nan() || dof < 1.0)
                {
                    return error(
                        format!("{}[3]", f()),
                        format!("dof must be at least 1 (inf for a Gaussian), got {dof}"),
                    );
                }
            }
        }
    }
    if (sum - 1.0).abs() > MODE_PROBABILITY_TOLERANCE {
        return error(
            format!("{prefix}.modes"),
            format!("the probabilities sum to {sum}, not 1"),
        );
    }
    Ok(())
}

fn finite(field: impl FnOnce() -> String, value: f64) -> Result<(), SceneError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(SceneError::NotFinite {
            field: field(),
            value,
        })
    }
}

fn positive(field: impl Fn() -> String, value: f64) -> Result<(), SceneError> {
    finite(&field, value)?;
    if value > 0.0 {
        Ok(())
    } else {
        Err(SceneError::NotPositive {
            field: field(),
            value,
        })
    }
}

fn check_state(prefix: &str, state: &VehicleState) -> Result<(), SceneError> {
    const NAMES: [&str; 6] = ["x_m", "y_m", "vx_mps", "vy_mps", "ax_mps2", "ay_mps2"];
    for (name, value) in NAMES.iter().zip(state.to_array()) {
        finite(|| format!("{prefix}.{name}"), value)?;
    }
    Ok(())
}

fn check_size(prefix: &str, length_m: Option<f64>, width_m: Option<f64>) -> Result<(), SceneError> {
    if let Some(l) = length_m {
        positive(|| format!("{prefix}.length_m"), l)?;
    }
    if let Some(w) = width_m {
        positive(|| format!("{prefix}.width_m"), w)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene() -> Scene {
        Scene {
            horizon_s: 1.0,
            step_s: 0.2,
            lanes_y_m: Some(vec![2.0, 6.0]),
            ego: SceneEgo {
                state: VehicleState {
                    x_m: 0.0,
                    y_m: 2.0,
                    vx_mps: 30.0,
                    vy_mps: 0.0,
                    ax_mps2: 0.0,
                    ay_mps2: 0.0,
                },
                length_m: None,
                width_m: None,
            },
            others: vec![SceneVehicle {
                id: 7,
                state: VehicleState {
                    x_m: 40.0,
                    y_m: 2.0,
                    vx_mps: 20.0,
                    vy_mps: 0.0,
                    ax_mps2: 0.0,
                    ay_mps2: 0.0,
                },
                length_m: Some(5.21),
                width_m: Some(2.04),
                slot: Some("ef".into()),
                predicted: Some((1..=5).map(|k| [40.0 + 4.0 * k as f64, 2.0]).collect()),
                modes: None,
            }],
        }
    }

    #[test]
    fn hostile_sizes_are_refused_naming_the_limit() {
        let mut s = scene();
        let one = s.others[0].clone();
        s.others = (0..100_000u64)
            .map(|id| SceneVehicle { id, ..one.clone() })
            .collect();
        let err = s.validate().unwrap_err().to_string();
        assert!(
            err.contains("others (count) = 100000") && err.contains("10000"),
            "{err}"
        );
        let mut s = scene();
        s.horizon_s = 1e6;
        s.others[0].predicted = None;
        assert!(
            s.validate()
                .unwrap_err()
                .to_string()
                .contains("horizon_s = 1000000")
        );
        let mut s = scene();
        s.step_s = 1e-5;
        s.others[0].predicted = None;
        assert!(
            s.validate()
                .unwrap_err()
                .to_string()
                .contains("horizon_s / step_s")
        );
    }

    fn two_modes() -> Vec<SceneMode> {
        let path = |y: f64| (1..=5).map(|k| [40.0 + 4.0 * k as f64, y]).collect();
        vec![
            SceneMode {
                probability: 0.7,
                predicted: path(2.0),
                covariance: Some(vec![vec![0.1, 0.05, 0.0]; 5]),
            },
            SceneMode {
                probability: 0.3,
                predicted: path(6.0),
                covariance: None,
            },
        ]
    }

    #[test]
    fn modes_are_checked_naming_vehicle_and_field() {
        let mut s = scene();
        s.others[0].predicted = None;
        s.others[0].modes = Some(two_modes());
        assert_eq!(s.validate(), Ok(()));
        assert_eq!(s.others[0].most_probable_path().unwrap()[0], [44.0, 2.0]);
        let reason = |s: &Scene| s.validate().unwrap_err().to_string();

        let mut both = s.clone();
        both.others[0].predicted = Some(vec![[0.0, 0.0]; 5]);
        assert!(reason(&both).starts_with("others[0].modes: a vehicle has either"));
        let mut empty = s.clone();
        empty.others[0].modes = Some(vec![]);
        assert!(reason(&empty).contains("empty"), "{}", reason(&empty));
        for bad in [-0.1, 0.0, f64::NAN] {
            let mut m = s.clone();
            m.others[0].modes.as_mut().unwrap()[1].probability = bad;
            assert!(
                reason(&m).starts_with("others[0].modes[1].probability"),
                "{}",
                reason(&m)
            );
        }
        let mut sum = s.clone();
        sum.others[0].modes.as_mut().unwrap()[1].probability = 0.2;
        assert!(reason(&sum).contains("sum to 0.8999"), "{}", reason(&sum));
        let mut short = s.clone();
        short.others[0].modes.as_mut().unwrap()[1].predicted.pop();
        assert!(reason(&short).starts_with("others[0].modes[1].predicted has 4 points"));
        let mut cov = s.clone();
        cov.others[0].modes.as_mut().unwrap()[0]
            .covariance
            .as_mut()
            .unwrap()[2] = vec![0.1, 0.1];
        assert!(reason(&cov).starts_with("others[0].modes[0].covariance[2]: has 2 values"));
        let mut rho = s.clone();
        rho.others[0].modes.as_mut().unwrap()[0]
            .covariance
            .as_mut()
            .unwrap()[1] = vec![0.1, 0.1, 1.0];
        assert!(reason(&rho).starts_with("others[0].modes[0].covariance[1][2]"));
        let mut dof = s.clone();
        dof.others[0].modes.as_mut().unwrap()[0]
            .covariance
            .as_mut()
            .unwrap()[1] = vec![0.1, 0.1, 0.0, 0.5];
        assert!(reason(&dof).starts_with("others[0].modes[0].covariance[1][3]"));
        // The JSON schema of the module docs parses.
        let json = r#"{"probability": 0.3, "predicted": [[44.0, 6.0]], "covariance": [[0.1, 0.05, 0.0, 3.0]]}"#;
        let mode: SceneMode = serde_json::from_str(json).unwrap();
        let law = mode.law(0.2).unwrap();
        assert_eq!(law.dof, vec![3.0]);
        assert_eq!(SceneMode::from_prediction(0.3, &law), mode);
    }

    #[test]
    fn valid_scene_passes_and_counts_steps() {
        let s = scene();
        assert_eq!(s.validate(), Ok(()));
        assert_eq!(s.n_steps(), 5);
    }

    #[test]
    fn errors_name_the_field() {
        let mut s = scene();
        s.others[0].predicted.as_mut().unwrap()[3][1] = f64::NAN;
        let err = s.validate().unwrap_err();
        assert!(
            matches!(&err, SceneError::NotFinite { field, .. } if field == "others[0].predicted[3][1]")
        );

        let mut s = scene();
        s.others[0].width_m = Some(-2.0);
        let err = s.validate().unwrap_err();
        assert_eq!(
            err.to_string(),
            "others[0].width_m must be positive, got -2"
        );

        let mut s = scene();
        s.others[0].predicted.as_mut().unwrap().pop();
        assert_eq!(
            s.validate(),
            Err(SceneError::PredictedCount {
                field: "others[0].predicted".into(),
                expected: 5,
                got: 4
            })
        );

        let mut s = scene();
        s.ego.state.vx_mps = f64::INFINITY;
        assert!(
            s.validate()
                .unwrap_err()
                .to_string()
                .starts_with("ego.vx_mps")
        );

        let mut s = scene();
        s.step_s = 0.3;
        assert!(matches!(
            s.validate(),
            Err(SceneError::HorizonNotMultiple { .. })
        ));

        let mut s = scene();
        s.others.push(s.others[0].clone());
        assert!(matches!(
            s.validate(),
            Err(SceneError::DuplicateId { id: 7, .. })
        ));

        let mut s = scene();
        s.others[0].slot = Some("front".into());
        assert!(
            matches!(s.validate(), Err(SceneError::Slot { field, .. }) if field == "others[0].slot")
        );
        let mut s = scene();
        let mut second = s.others[0].clone();
        second.id = 8;
        s.others.push(second);
        assert!(
            matches!(s.validate(), Err(SceneError::Slot { field, .. }) if field == "others[1].slot")
        );

        let mut s = scene();
        s.lanes_y_m = Some(vec![]);
        assert_eq!(s.validate(), Err(SceneError::NoLanes));
    }
}
