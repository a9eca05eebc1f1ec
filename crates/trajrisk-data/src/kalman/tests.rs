use super::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use trajrisk_core::{RecordedTrack, VehicleSize, VehicleState};

fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    // Box-Muller.
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

fn noise(q: f64, r: f64, tau: f64) -> AxisNoise {
    AxisNoise {
        process_psd: q,
        measurement_var_m2: r,
        accel_time_constant_s: tau,
    }
}

/// Draws `n` states of the exactly discretised model with `truth`'s process noise (for
/// `Singer` from its stationary law) and returns the true states and the positions
/// measured with `truth`'s variance.
fn simulate(
    model: KalmanModel,
    truth: AxisNoise,
    dt: f64,
    n: usize,
    rng: &mut ChaCha8Rng,
) -> (Vec<AxisState>, Vec<f64>) {
    let (f, q_unit) = model.transition(dt, truth.accel_time_constant_s);
    let qm = q_unit.map(|row| row.map(|v| v * truth.process_psd));
    // Cholesky factor of Q (3x3, positive definite; CV uses the 2x2 block).
    let dim = if model == KalmanModel::ConstantVelocity {
        2
    } else {
        3
    };
    let mut l = [[0.0; 3]; 3];
    for i in 0..dim {
        for j in 0..=i {
            let s: f64 = (0..j).map(|k| l[i][k] * l[j][k]).sum();
            l[i][j] = if i == j {
                (qm[i][i] - s).sqrt()
            } else {
                (qm[i][j] - s) / l[j][j]
            };
        }
    }
    let a0 = match model {
        KalmanModel::Singer => truth.process_psd.sqrt() * gaussian(rng),
        _ => 0.0,
    };
    let mut x = [0.0, 25.0, a0];
    let r = truth.measurement_var_m2;
    let (mut states, mut z) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for _ in 0..n {
        states.push(x);
        z.push(x[0] + r.sqrt() * gaussian(rng));
        let w: Vec<f64> = (0..dim).map(|_| gaussian(rng)).collect();
        let mut xn = [0.0; 3];
        for i in 0..3 {
            xn[i] = (0..3).map(|k| f[i][k] * x[k]).sum::<f64>()
                + (0..dim).map(|k| l[i][k] * w[k]).sum::<f64>();
        }
        x = xn;
    }
    (states, z)
}

fn recording(tracks: Vec<(Vec<f64>, Vec<f64>)>, first_frames: &[i64]) -> Recording {
    Recording {
        recording_id: 1,
        frame_rate_hz: 10.0,
        carriageways: Vec::new(),
        tracks: tracks
            .into_iter()
            .zip(first_frames)
            .enumerate()
            .map(|(i, ((x, y), &first))| RecordedTrack {
                track_id: i as i64,
                carriageway: 0,
                first_frame: first,
                size: VehicleSize::default(),
                lane: vec![0; x.len()],
                states: x
                    .iter()
                    .zip(&y)
                    .map(|(&x_m, &y_m)| VehicleState {
                        x_m,
                        y_m,
                        ..VehicleState::default()
                    })
                    .collect(),
            })
            .collect(),
    }
}

/// Known linear systems with white noise of known variances: the pooled estimates of a
/// recording are within a few per cent of the truth, per axis and for every model
/// (`Singer`'s time constant too).
#[test]
fn noise_estimates_recover_known_variances() {
    let dt = 0.1;
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    // NGSIM-like orders of magnitude, per axis.
    for (model, x, y) in [
        (
            KalmanModel::ConstantAcceleration,
            noise(2.0, 0.02, 0.0),
            noise(0.1, 0.005, 0.0),
        ),
        (
            KalmanModel::ConstantVelocity,
            noise(0.5, 0.02, 0.0),
            noise(0.05, 0.01, 0.0),
        ),
        (
            KalmanModel::Singer,
            noise(0.5, 0.02, 2.0),
            noise(0.04, 0.005, 0.7),
        ),
    ] {
        let tracks: Vec<_> = (0..200)
            .map(|_| {
                let (_, zx) = simulate(model, x, dt, 400, &mut rng);
                let (_, zy) = simulate(model, y, dt, 400, &mut rng);
                (zx, zy)
            })
            .collect();
        let firsts: Vec<i64> = (0..200).map(|i| (i % 17) * 13).collect();
        let rec = recording(tracks, &firsts);
        let h = NoiseHistory::from_recording(&rec, model);
        let [nx, ny] = h.at(10_000).unwrap();
        for (got, truth) in [(nx, x), (ny, y)] {
            let eq = (got.process_psd / truth.process_psd - 1.0).abs();
            let er = (got.measurement_var_m2 / truth.measurement_var_m2 - 1.0).abs();
            let et = match model {
                KalmanModel::Singer => {
                    (got.accel_time_constant_s / truth.accel_time_constant_s - 1.0).abs()
                }
                _ => 0.0,
            };
            assert!(
                eq < 0.1 && er < 0.05 && et < 0.15,
                "{model:?}: {got:?} against {truth:?}"
            );
        }
    }
}

/// The estimate at a frame uses no position after it: moving every later position leaves
/// it unchanged, and it does change once the frame sees them.
#[test]
fn noise_at_a_frame_ignores_later_positions() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let model = KalmanModel::ConstantAcceleration;
    let tracks: Vec<_> = (0..5)
        .map(|_| {
            let (_, x) = simulate(model, noise(1.0, 0.02, 0.0), 0.1, 100, &mut rng);
            let (_, y) = simulate(model, noise(0.1, 0.01, 0.0), 0.1, 100, &mut rng);
            (x, y)
        })
        .collect();
    let firsts = [0, 10, 20, 30, 200];
    let a = recording(tracks.clone(), &firsts);
    let mut b = a.clone();
    for t in &mut b.tracks {
        for (k, s) in t.states.iter_mut().enumerate() {
            if t.first_frame + k as i64 > 60 {
                s.x_m += 3.0 * (k as f64).sin();
                s.y_m -= 2.0;
            }
        }
    }
    let (ha, hb) = (
        NoiseHistory::from_recording(&a, model),
        NoiseHistory::from_recording(&b, model),
    );
    for f in [5, 40, 59, 60] {
        assert_eq!(ha.at(f), hb.at(f), "frame {f}");
    }
    assert_ne!(ha.at(61), hb.at(61));
    assert_eq!(ha.at(-1), None);
    // A gap between tracks holds the last covered frame's sums.
    assert_eq!(ha.at(150), ha.at(129));
}

/// The filter's error at the end of many independent runs of the known system has the
/// covariance the filter claims (its steady-state P): each diagonal element within four
/// standard errors of a variance estimate from that many trials.
#[test]
fn steady_state_error_matches_the_riccati_covariance() {
    let dt = 0.1;
    let trials = 3000;
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for (model, noise) in [
        (KalmanModel::ConstantAcceleration, noise(2.0, 0.02, 0.0)),
        (KalmanModel::ConstantVelocity, noise(0.5, 0.02, 0.0)),
        (KalmanModel::Singer, noise(0.5, 0.02, 1.5)),
    ] {
        let p = steady_state_covariance(model, noise, dt, 500);
        let mut sq = [0.0f64; 3];
        for _ in 0..trials {
            let (truth, z) = simulate(model, noise, dt, 120, &mut rng);
            let est = filter(model, noise, dt, &z);
            let (t, e) = (truth[119], est[119]);
            for i in 0..3 {
                sq[i] += (e[i] - t[i]).powi(2);
            }
        }
        // The variance estimate of n Gaussian draws has a relative standard error sqrt(2/n).
        let tol = 4.0 * (2.0 / trials as f64).sqrt();
        let states = if model == KalmanModel::ConstantVelocity {
            2
        } else {
            3
        };
        for i in 0..states {
            let empirical = sq[i] / trials as f64;
            let ratio = empirical / p[i][i];
            assert!(
                (ratio - 1.0).abs() < tol,
                "{model:?} state {i}: empirical {empirical:.3e}, P {:.3e}",
                p[i][i]
            );
        }
        // 120 steps are steady state: P no longer changes.
        let p120 = steady_state_covariance(model, noise, dt, 119);
        assert!((p120[0][0] / p[0][0] - 1.0).abs() < 1e-6);
    }
}

#[test]
fn a_noise_free_line_is_followed_exactly() {
    let z: Vec<f64> = (0..40).map(|i| 3.0 + 12.0 * i as f64 * 0.1).collect();
    let n = noise_of(KalmanModel::ConstantAcceleration, &z, &z, 0.1).unwrap();
    assert_eq!(n[0].measurement_var_m2, MIN_MEASUREMENT_VAR_M2);
    let s = filter(KalmanModel::ConstantAcceleration, n[0], 0.1, &z);
    let last = s[39];
    assert!((last[0] - z[39]).abs() < 1e-6, "{last:?}");
    assert!((last[1] - 12.0).abs() < 1e-4, "{last:?}");
    assert!(last[2].abs() < 1e-3, "{last:?}");
}
