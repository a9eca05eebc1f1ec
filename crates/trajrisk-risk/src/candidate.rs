//! Ego candidate trajectories (eq. 14): constant longitudinal acceleration, lateral quintic.

use serde::{Deserialize, Serialize};

/// Lateral behaviour of a candidate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Lateral {
    /// Stay in (or return to the centre of) the current lane.
    Keep,
    /// Change to the adjacent lane on the left (larger y).
    Left,
    /// Change to the adjacent lane on the right (smaller y).
    Right,
}

impl Lateral {
    /// The name used in files and on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            Lateral::Keep => "keep",
            Lateral::Left => "left",
            Lateral::Right => "right",
        }
    }
}

/// Longitudinal behaviour class of a candidate, from its a_x and a threshold.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Longitudinal {
    /// a_x above the threshold.
    Accelerate,
    /// |a_x| within the threshold.
    Constant,
    /// a_x below minus the threshold.
    Decelerate,
}

impl Longitudinal {
    /// Class of `accel_mps2` given the constant-speed threshold (m/s²).
    pub fn classify(accel_mps2: f64, threshold_mps2: f64) -> Self {
        if accel_mps2 > threshold_mps2 {
            Longitudinal::Accelerate
        } else if accel_mps2 < -threshold_mps2 {
            Longitudinal::Decelerate
        } else {
            Longitudinal::Constant
        }
    }

    /// The name used in files.
    pub fn as_str(self) -> &'static str {
        match self {
            Longitudinal::Accelerate => "accelerate",
            Longitudinal::Constant => "constant",
            Longitudinal::Decelerate => "decelerate",
        }
    }
}

/// A lateral target: behaviour and the lane centre it ends in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LateralTarget {
    /// Behaviour.
    pub lateral: Lateral,
    /// Lane centre reached at t0 + t_f, m.
    pub target_y_m: f64,
}

/// The lateral targets available from `y_m`: the nearest lane centre (keep), and the nearest
/// centres to its left and right within `max_lane_change_m` of it (lanes farther away belong
/// to another carriageway). Keep first, then left, then right.
pub fn lateral_targets(y_m: f64, lanes_y_m: &[f64], max_lane_change_m: f64) -> Vec<LateralTarget> {
    let Some(own) = lanes_y_m
        .iter()
        .copied()
        .min_by(|a, b| (a - y_m).abs().total_cmp(&(b - y_m).abs()))
    else {
        return Vec::new();
    };
    let mut targets = vec![LateralTarget {
        lateral: Lateral::Keep,
        target_y_m: own,
    }];
    let left = lanes_y_m
        .iter()
        .copied()
        .filter(|&y| y > own && y - own <= max_lane_change_m)
        .min_by(f64::total_cmp);
    let right = lanes_y_m
        .iter()
        .copied()
        .filter(|&y| y < own && own - y <= max_lane_change_m)
        .max_by(f64::total_cmp);
    if let Some(y) = left {
        targets.push(LateralTarget {
            lateral: Lateral::Left,
            target_y_m: y,
        });
    }
    if let Some(y) = right {
        targets.push(LateralTarget {
            lateral: Lateral::Right,
            target_y_m: y,
        });
    }
    targets
}

/// Quintic `y(t) = c0 + c1 t + ... + c5 t⁵` on `[0, duration_s]` (t in s since t0) from
/// `(y, vy, ay)` at 0 to `(target, 0, 0)` at `duration_s`; constant after that.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quintic {
    /// Coefficients c0..c5 (m, m/s, m/s², m/s³, m/s⁴, m/s⁵).
    pub coeffs: [f64; 6],
    /// Duration t_f, s.
    pub duration_s: f64,
}

impl Quintic {
    /// The quintic meeting the six boundary conditions.
    ///
    /// ```
    /// use trajrisk_risk::candidate::Quintic;
    /// let q = Quintic::new(2.0, 0.0, 0.0, 6.0, 5.0);
    /// let (y, vy, ay) = q.eval(5.0);
    /// assert!((y - 6.0).abs() < 1e-12 && vy.abs() < 1e-12 && ay.abs() < 1e-12);
    /// ```
    pub fn new(y_m: f64, vy_mps: f64, ay_mps2: f64, target_y_m: f64, duration_s: f64) -> Self {
        let t = duration_s;
        let (t2, t3) = (t * t, t * t * t);
        let h = target_y_m - y_m - vy_mps * t - 0.5 * ay_mps2 * t2;
        let v = -vy_mps - ay_mps2 * t;
        let a = -ay_mps2;
        Self {
            coeffs: [
                y_m,
                vy_mps,
                0.5 * ay_mps2,
                (20.0 * h - 8.0 * v * t + a * t2) / (2.0 * t3),
                (-30.0 * h + 14.0 * v * t - 2.0 * a * t2) / (2.0 * t3 * t),
                (12.0 * h - 6.0 * v * t + a * t2) / (2.0 * t3 * t2),
            ],
            duration_s,
        }
    }

    /// Position (m), velocity (m/s) and acceleration (m/s²) at `t_s`.
    #[inline]
    pub fn eval(&self, t_s: f64) -> (f64, f64, f64) {
        let t = t_s.clamp(0.0, self.duration_s);
        let [c0, c1, c2, c3, c4, c5] = self.coeffs;
        let y = c0 + t * (c1 + t * (c2 + t * (c3 + t * (c4 + t * c5))));
        if t_s >= self.duration_s {
            return (y, 0.0, 0.0);
        }
        let vy = c1 + t * (2.0 * c2 + t * (3.0 * c3 + t * (4.0 * c4 + t * 5.0 * c5)));
        let ay = 2.0 * c2 + t * (6.0 * c3 + t * (12.0 * c4 + t * 20.0 * c5));
        (y, vy, ay)
    }

    /// Fourth derivative at `t_s`, m/s⁴ (linear in t).
    fn snap(&self, t_s: f64) -> f64 {
        24.0 * self.coeffs[4] + 120.0 * self.coeffs[5] * t_s
    }

    /// An upper bound of |lateral acceleration| over `[t_a, t_b]` ⊂ `[0, duration_s]`, m/s².
    ///
    /// The acceleration differs from its chord by at most `(t_b - t_a)²/8` times the largest
    /// |fourth derivative|, which is linear and so largest at an end.
    pub fn accel_bound_mps2(&self, t_a: f64, t_b: f64) -> f64 {
        let (_, _, aa) = self.eval(t_a);
        let (_, _, ab) = self.eval(t_b);
        let h = t_b - t_a;
        aa.abs().max(ab.abs()) + h * h / 8.0 * self.snap(t_a).abs().max(self.snap(t_b).abs())
    }
}

/// One ego candidate: constant longitudinal acceleration (speed clamped at zero, no reversing)
/// and a lateral quintic to a lane centre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EgoCandidate {
    /// Longitudinal position at t0, m.
    pub x0_m: f64,
    /// Longitudinal velocity at t0, m/s.
    pub vx0_mps: f64,
    /// Candidate longitudinal acceleration a_x, m/s².
    pub accel_mps2: f64,
    /// Time at which the longitudinal speed reaches zero (infinite when it never does), s.
    pub stop_s: f64,
    /// Lateral profile.
    pub lateral: Quintic,
}

impl EgoCandidate {
    /// The candidate from the ego's state at t0, a_x, and the lateral profile.
    pub fn new(x0_m: f64, vx0_mps: f64, accel_mps2: f64, lateral: Quintic) -> Self {
        // The speed stops at zero when the acceleration opposes the motion.
        let stop_s = if vx0_mps * accel_mps2 < 0.0 {
            -vx0_mps / accel_mps2
        } else if vx0_mps == 0.0 && accel_mps2 != 0.0 {
            // Standing still and asked to accelerate: moves forward only.
            if accel_mps2 > 0.0 { f64::INFINITY } else { 0.0 }
        } else {
            f64::INFINITY
        };
        Self {
            x0_m,
            vx0_mps,
            accel_mps2,
            stop_s,
            lateral,
        }
    }

    /// Longitudinal position (m) and velocity (m/s) at `t_s`.
    #[inline]
    pub fn longitudinal(&self, t_s: f64) -> (f64, f64) {
        let t = t_s.min(self.stop_s);
        let x = self.x0_m + t * (self.vx0_mps + 0.5 * self.accel_mps2 * t);
        let vx = if t_s >= self.stop_s {
            0.0
        } else {
            self.vx0_mps + self.accel_mps2 * t
        };
        (x, vx)
    }
}

/// Continuous-time motion of a box centre, evaluated in s since t0.
pub trait Motion {
    /// Centre position (m) and velocity (m/s) at `t_s`.
    fn kinematics(&self, t_s: f64) -> ([f64; 2], [f64; 2]);
    /// Upper bounds of |a_x| and |a_y| over `[t_a, t_b]`, m/s².
    fn accel_bounds_mps2(&self, t_a: f64, t_b: f64) -> [f64; 2];
}

impl Motion for EgoCandidate {
    #[inline]
    fn kinematics(&self, t_s: f64) -> ([f64; 2], [f64; 2]) {
        let (x, vx) = self.longitudinal(t_s);
        let (y, vy, _) = self.lateral.eval(t_s);
        ([x, y], [vx, vy])
    }

    fn accel_bounds_mps2(&self, t_a: f64, t_b: f64) -> [f64; 2] {
        let ax = if t_a >= self.stop_s {
            0.0
        } else {
            self.accel_mps2.abs()
        };
        [ax, self.lateral.accel_bound_mps2(t_a, t_b)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quintic_meets_all_six_boundary_conditions() {
        let (y0, vy0, ay0, yf, tf) = (2.3, 0.4, -0.2, 6.0, 5.0);
        let q = Quintic::new(y0, vy0, ay0, yf, tf);
        let (y, vy, ay) = q.eval(0.0);
        assert!((y - y0).abs() < 1e-12);
        assert!((vy - vy0).abs() < 1e-12);
        assert!((ay - ay0).abs() < 1e-12);
        // Evaluate the polynomial itself at t_f (not the clamped branch).
        let c = q.coeffs;
        let t = tf;
        let y = c
            .iter()
            .enumerate()
            .map(|(k, c)| c * t.powi(k as i32))
            .sum::<f64>();
        let vy = (1..6)
            .map(|k| k as f64 * c[k] * t.powi(k as i32 - 1))
            .sum::<f64>();
        let ay = (2..6)
            .map(|k| (k * (k - 1)) as f64 * c[k] * t.powi(k as i32 - 2))
            .sum::<f64>();
        assert!((y - yf).abs() < 1e-10, "y(tf) = {y}");
        assert!(vy.abs() < 1e-10, "vy(tf) = {vy}");
        assert!(ay.abs() < 1e-10, "ay(tf) = {ay}");
    }

    #[test]
    fn quintic_accel_bound_covers_dense_samples() {
        let q = Quintic::new(2.0, 0.5, 0.3, 6.0, 5.0);
        for k in 0..50 {
            let (ta, tb) = (0.1 * k as f64, 0.1 * (k + 1) as f64);
            let bound = q.accel_bound_mps2(ta, tb);
            for j in 0..=20 {
                let (_, _, a) = q.eval(ta + 0.1 * j as f64 / 20.0);
                assert!(a.abs() <= bound + 1e-12);
            }
        }
    }

    #[test]
    fn braking_stops_and_does_not_reverse() {
        let c = EgoCandidate::new(0.0, 10.0, -5.0, Quintic::new(2.0, 0.0, 0.0, 2.0, 5.0));
        assert_eq!(c.stop_s, 2.0);
        let (x, vx) = c.longitudinal(4.0);
        assert!((x - 10.0).abs() < 1e-12);
        assert_eq!(vx, 0.0);
        let (x, vx) = c.longitudinal(1.0);
        assert!((x - 7.5).abs() < 1e-12 && (vx - 5.0).abs() < 1e-12);
    }

    #[test]
    fn lateral_targets_stay_on_the_carriageway() {
        let lanes = [2.0, 6.0, 14.4, 18.4];
        let t = lateral_targets(2.1, &lanes, 6.0);
        assert_eq!(t.len(), 2);
        assert_eq!((t[0].lateral, t[0].target_y_m), (Lateral::Keep, 2.0));
        assert_eq!((t[1].lateral, t[1].target_y_m), (Lateral::Left, 6.0));
        let t = lateral_targets(6.0, &lanes, 6.0);
        assert_eq!(t.len(), 2);
        assert_eq!((t[1].lateral, t[1].target_y_m), (Lateral::Right, 2.0));
        let t = lateral_targets(6.0, &[2.0, 6.0, 10.0], 6.0);
        assert_eq!(t.len(), 3);
    }

    #[test]
    fn behaviour_classes_follow_the_threshold() {
        assert_eq!(Longitudinal::classify(0.5, 0.5), Longitudinal::Constant);
        assert_eq!(Longitudinal::classify(0.6, 0.5), Longitudinal::Accelerate);
        assert_eq!(Longitudinal::classify(-0.6, 0.5), Longitudinal::Decelerate);
    }
}
