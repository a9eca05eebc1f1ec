//! The time protocol of samples: how far apart their points are and how many there are. One
//! vocabulary for every crate: a sample cache is prepared with a protocol (its manifest says
//! which), a model is trained on one (its run directory records it), and a cache or scene of
//! another protocol is refused by that model rather than silently mis-scored.

use std::fmt;

use serde::{Deserialize, Serialize};

/// Steps equal within this many seconds are the same step.
const STEP_TOLERANCE_S: f64 = 1e-9;

/// Sampling of one sample's history and future.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeProtocol {
    /// Time between consecutive points, s.
    pub step_s: f64,
    /// History points, the last one at t0 (16 = 3 s at 0.2 s, t0 included).
    pub history_len: usize,
    /// Future points, the first one at t0 + `step_s` (25 = 5 s at 0.2 s).
    pub future_len: usize,
}

impl TimeProtocol {
    /// The paper's protocol: 0.2 s steps, 3 s of history (16 points with t0), 5 s of future.
    pub const PAPER: Self = Self {
        step_s: 0.2,
        history_len: 16,
        future_len: 25,
    };

    /// The prediction horizon, s.
    pub fn horizon_s(&self) -> f64 {
        self.future_len as f64 * self.step_s
    }

    /// The history's span before t0, s.
    pub fn history_s(&self) -> f64 {
        self.history_len.saturating_sub(1) as f64 * self.step_s
    }

    /// Whether both describe the same sampling (steps equal to within a nanosecond).
    pub fn same_as(&self, other: &Self) -> bool {
        self.history_len == other.history_len
            && self.future_len == other.future_len
            && (self.step_s - other.step_s).abs() <= STEP_TOLERANCE_S
    }

    /// `Ok` when `data` has this (the model's) protocol, else the mismatch naming both.
    pub fn check_data(&self, data: &Self) -> Result<(), ProtocolMismatch> {
        if self.same_as(data) {
            Ok(())
        } else {
            Err(ProtocolMismatch {
                model: *self,
                data: *data,
            })
        }
    }
}

impl Default for TimeProtocol {
    fn default() -> Self {
        Self::PAPER
    }
}

impl fmt::Display for TimeProtocol {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "step_s = {} s, history_len = {} points (t0 included), future_len = {} points ({} s horizon)",
            self.step_s,
            self.history_len,
            self.future_len,
            // Shortest decimal of the horizon at 1e-9 s, so that 25 x 0.24 prints 6, not 5.999...
            (self.horizon_s() * 1e9).round() / 1e9
        )
    }
}

/// Data of one time protocol met a model trained on another.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("time protocol mismatch: the model was trained on {model}, the data has {data}")]
pub struct ProtocolMismatch {
    /// The model's protocol.
    pub model: TimeProtocol,
    /// The data's protocol.
    pub data: TimeProtocol,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_protocol_spans_3_s_and_5_s() {
        let p = TimeProtocol::PAPER;
        assert!((p.history_s() - 3.0).abs() < 1e-12);
        assert!((p.horizon_s() - 5.0).abs() < 1e-12);
    }

    #[test]
    fn a_different_step_with_the_same_shapes_is_a_mismatch_naming_both() {
        let data = TimeProtocol {
            step_s: 0.24,
            ..TimeProtocol::PAPER
        };
        let err = TimeProtocol::PAPER.check_data(&data).unwrap_err();
        let text = err.to_string();
        assert!(text.contains("step_s = 0.2 s"), "{text}");
        assert!(text.contains("step_s = 0.24 s"), "{text}");
        assert!(text.contains("6 s horizon"), "{text}");
        // 0.2 accumulated differently is still 0.2.
        let same = TimeProtocol {
            step_s: 0.1 + 0.1,
            ..TimeProtocol::PAPER
        };
        assert!(TimeProtocol::PAPER.check_data(&same).is_ok());
        let shorter = TimeProtocol {
            future_len: 24,
            ..TimeProtocol::PAPER
        };
        assert!(TimeProtocol::PAPER.check_data(&shorter).is_err());
    }
}
