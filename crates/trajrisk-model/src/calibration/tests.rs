//! Tests of the calibration: fits recover known laws from synthetic truths, files are
//! checked.

use super::*;

/// splitmix64 + Box-Muller, as in core's metrics tests.
fn normals(seed: u64, n: usize) -> Vec<(f64, f64)> {
    let mut state = seed;
    let mut uniform = || {
        state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        ((z >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    };
    (0..n)
        .map(|_| {
            let (u, v) = (uniform(), uniform());
            let r = (-2.0 * u.ln()).sqrt();
            let a = 2.0 * std::f64::consts::PI * v;
            (r * a.cos(), r * a.sin())
        })
        .collect()
}

fn unit(sigma_m: f64) -> Gaussian2 {
    Gaussian2 {
        mu_x_m: 0.0,
        mu_y_m: 0.0,
        sigma_x_m: sigma_m,
        sigma_y_m: sigma_m,
        rho: 0.0,
    }
}

#[test]
fn recovers_the_true_variance_of_overconfident_sigmas() {
    // Truth with sigma 1 at step 0 and 3 at step 1; the model says 0.5 at both steps, so
    // the right covariance multipliers are 4 and 36.
    let draws = normals(3, 40_000);
    let mut fit = CalibrationFit::new(2);
    let pred = [unit(0.5), unit(0.5)];
    for pair in draws.chunks_exact(2) {
        let truth = [[pair[0].0, pair[0].1], [3.0 * pair[1].0, 3.0 * pair[1].1]];
        fit.add(&pred, &truth);
    }
    let cal = fit
        .finish("val", 0.2, ScaleRule::max_likelihood(0.0))
        .unwrap();
    assert!((cal.variance_scale[0] / 4.0 - 1.0).abs() < 0.03, "{cal:?}");
    assert!((cal.variance_scale[1] / 36.0 - 1.0).abs() < 0.03, "{cal:?}");
    // The NLL after the scales equals the NLL of the true Gaussians, recomputed directly.
    let mut direct = [0.0; 2];
    for pair in draws.chunks_exact(2) {
        direct[0] += cal.apply(0, pred[0]).nll(pair[0].0, pair[0].1);
        direct[1] += cal.apply(1, pred[1]).nll(3.0 * pair[1].0, 3.0 * pair[1].1);
    }
    for (k, sum) in direct.iter().enumerate() {
        let want = sum / cal.samples as f64;
        assert!((cal.nll_after[k] - want).abs() < 1e-9, "{k}");
        assert!(cal.nll_after[k] < cal.nll_before[k]);
    }
}

#[test]
fn a_student_t_fit_recovers_the_law_of_the_errors() {
    // Truth at step 0: a t with 3 degrees of freedom and scale 1 (a normal pair divided by
    // sqrt(chi²_3 / 3), the chi-square from three more normals); at step 1 a Gaussian of
    // sigma 3. The model says sigma 0.5 at both: scale 4 with dof 3, then scale 36 with a
    // dof at the top of the range (a Gaussian).
    let draws = normals(23, 5 * 30_000);
    let mut fit = CalibrationFit::new(2);
    let pred = [unit(0.5), unit(0.5)];
    let mut truths = Vec::new();
    for d in draws.chunks_exact(5) {
        let w = ((d[1].0.powi(2) + d[1].1.powi(2) + d[2].0.powi(2)) / 3.0).sqrt();
        let truth = [[d[0].0 / w, d[0].1 / w], [3.0 * d[3].0, 3.0 * d[3].1]];
        fit.add(&pred, &truth);
        truths.push(truth);
    }
    let coverage = fit
        .finish("val", 0.2, ScaleRule::student_t(CalibrationLaw::StudentT))
        .unwrap();
    // The coverage fit rests on two quantiles, so it is looser than maximum likelihood;
    // a Gaussian's d² ratio may come out just below the top of the dof range's.
    assert_eq!(coverage.method, "student_t_coverage");
    assert!(
        (coverage.variance_scale[0] / 4.0 - 1.0).abs() < 0.1,
        "{coverage:?}"
    );
    assert!((coverage.dof[0] - 3.0).abs() < 0.6, "{coverage:?}");
    assert!(
        (coverage.variance_scale[1] / 36.0 - 1.0).abs() < 0.05,
        "{coverage:?}"
    );
    assert!(coverage.dof[1] > 20.0, "{coverage:?}");
    let cal = fit
        .finish(
            "val",
            0.2,
            ScaleRule::student_t(CalibrationLaw::StudentTMaxLikelihood),
        )
        .unwrap();
    assert_eq!(cal.law, CalibrationLaw::StudentTMaxLikelihood);
    assert!((cal.variance_scale[0] / 4.0 - 1.0).abs() < 0.04, "{cal:?}");
    assert!((cal.dof[0] - 3.0).abs() < 0.25, "{cal:?}");
    assert!((cal.variance_scale[1] / 36.0 - 1.0).abs() < 0.04, "{cal:?}");
    assert!(cal.dof[1] > 50.0, "{cal:?}");
    // Maximum likelihood is the best NLL, the coverage fit close to it.
    for k in 0..2 {
        assert!(cal.nll_after[k] <= coverage.nll_after[k] + 1e-9);
        assert!(coverage.nll_after[k] < cal.nll_after[k] + 0.01, "{k}");
    }
    // nll_after is the mean NLL of the calibrated laws, recomputed point by point, and it
    // beats the Gaussian fitted to the same windows where the truth is heavy-tailed.
    let gaussian = fit
        .finish("val", 0.2, ScaleRule::max_likelihood(0.0))
        .unwrap();
    for k in 0..2 {
        let direct = truths
            .iter()
            .map(|t| cal.tail(k).nll(&cal.apply(k, pred[k]), t[k][0], t[k][1]))
            .sum::<f64>()
            / truths.len() as f64;
        assert!((cal.nll_after[k] - direct).abs() < 1e-9, "{k}");
    }
    assert!(cal.nll_after[0] < gaussian.nll_after[0] - 0.05);
    assert!(cal.nll_after[1] < gaussian.nll_after[1] + 1e-3);
    // The file round-trips and checks; a Gaussian law with degrees of freedom does not.
    let dir = tempfile::tempdir().unwrap();
    cal.write(dir.path()).unwrap();
    let back = Calibration::read(dir.path()).unwrap().unwrap();
    let path = dir.path().join(FILE);
    assert!(back.check(&path, 2, 0.2).is_ok());
    let mut wrong = back.clone();
    wrong.law = CalibrationLaw::Gaussian;
    assert!(wrong.check(&path, 2, 0.2).is_err());
    for law in [
        CalibrationLaw::StudentT,
        CalibrationLaw::StudentTMaxLikelihood,
    ] {
        wrong = back.clone();
        wrong.law = law;
        wrong.dof.pop();
        let err = wrong.check(&path, 2, 0.2).unwrap_err().to_string();
        assert!(err.contains("dof has 1 entries"), "{err}");
    }
    wrong = back.clone();
    wrong.dof[1] = 0.5;
    let err = wrong.check(&path, 2, 0.2).unwrap_err().to_string();
    assert!(err.contains("dof[1]"), "{err}");
    let mut p = Prediction::gaussian(0.2, pred.to_vec());
    back.apply_prediction(&mut p);
    assert_eq!(p.tail(0), Tail::StudentT { dof: back.dof[0] });
    assert!(p.is_valid());
}

#[test]
fn a_student_t_fit_corrects_mis_proportioned_axes() {
    // The model says sigma 0.5 on both axes; the truth is a t with 4 degrees of freedom
    // and scales 1 m along x and 0.25 m along y (correlation 0.3): the ratio sigma_x /
    // sigma_y must be multiplied by 4 and the scale matrix left at c = 1.
    let draws = normals(31, 4 * 30_000);
    let rho: f64 = 0.3;
    let g = Gaussian2 { rho, ..unit(0.5) };
    let mut fit = CalibrationFit::new(1);
    for d in draws.chunks_exact(4) {
        let w = ((d[1].0.powi(2) + d[1].1.powi(2) + d[2].0.powi(2) + d[2].1.powi(2)) / 4.0).sqrt();
        let (a, b) = d[0];
        let truth = [
            1.0 * a / w,
            0.25 * (rho * a + (1.0 - rho * rho).sqrt() * b) / w,
        ];
        fit.add(&[g], &[truth]);
    }
    for law in [
        CalibrationLaw::StudentT,
        CalibrationLaw::StudentTMaxLikelihood,
    ] {
        let cal = fit.finish("val", 0.2, ScaleRule::student_t(law)).unwrap();
        assert!((cal.axis_ratio[0] / 4.0 - 1.0).abs() < 0.03, "{cal:?}");
        let fitted = cal.apply(0, g);
        assert!((fitted.sigma_x_m - 1.0).abs() < 0.05, "{fitted:?}");
        assert!((fitted.sigma_y_m - 0.25).abs() < 0.0125, "{fitted:?}");
        assert_eq!(fitted.rho, rho);
        assert!((cal.dof[0] - 4.0).abs() < 1.0, "{cal:?}");
    }
}

/// Below 500 windows the default law is the Gaussian's maximum-likelihood scale: for errors
/// drawn from a Gaussian of twice the predicted sigmas the scale is the mean squared
/// Mahalanobis distance over two, near 4; the t fitted by maximum likelihood stays reachable.
#[test]
fn few_windows_fall_back_to_the_gaussian_scale() {
    let draws = normals(41, 2 * 200);
    let mut fit = CalibrationFit::new(1);
    let mut sum_d2 = 0.0;
    for d in draws.chunks_exact(2) {
        let (ex, ey) = (2.0 * d[0].0, 2.0 * d[1].1);
        sum_d2 += ex * ex + ey * ey;
        fit.add(&[unit(1.0)], &[[ex, ey]]);
    }
    let few = fit
        .finish("val", 0.2, ScaleRule::student_t(CalibrationLaw::StudentT))
        .unwrap();
    assert!(
        few.method.starts_with("max_likelihood (fewer than 500"),
        "{}",
        few.method
    );
    assert_eq!(few.law, CalibrationLaw::Gaussian);
    assert!(few.dof.is_empty() && few.axis_ratio.is_empty());
    let expected = sum_d2 / 200.0 / 2.0;
    assert!((few.variance_scale[0] - expected).abs() < 1e-9 * expected);
    assert!(
        (few.variance_scale[0] - 4.0).abs() < 1.0,
        "{:?}",
        few.variance_scale
    );
    let t = fit
        .finish(
            "val",
            0.2,
            ScaleRule::student_t(CalibrationLaw::StudentTMaxLikelihood),
        )
        .unwrap();
    assert_eq!(t.method, "student_t_max_likelihood");
    assert_eq!(t.law, CalibrationLaw::StudentTMaxLikelihood);
    assert_eq!(t.dof.len(), 1);
}

#[test]
fn calibrated_sigmas_are_left_almost_alone() {
    let draws = normals(5, 20_000);
    let mut fit = CalibrationFit::new(1);
    for d in &draws {
        fit.add(&[unit(2.0)], &[[2.0 * d.0, 2.0 * d.1]]);
    }
    let cal = fit
        .finish("val", 0.2, ScaleRule::max_likelihood(0.0))
        .unwrap();
    assert!((cal.variance_scale[0] - 1.0).abs() < 0.03, "{cal:?}");
    assert!(cal.nll_after[0] <= cal.nll_before[0]);
}

#[test]
fn empty_or_broken_fits_and_files_are_refused() {
    assert!(
        CalibrationFit::new(3)
            .finish("val", 0.2, ScaleRule::max_likelihood(0.0))
            .is_none()
    );
    let dir = tempfile::tempdir().unwrap();
    assert!(Calibration::read(dir.path()).unwrap().is_none());
    let mut fit = CalibrationFit::new(2);
    fit.add(&[unit(1.0), unit(1.0)], &[[1.0, 0.0], [0.0, 2.0]]);
    let cal = fit
        .finish("val", 0.2, ScaleRule::max_likelihood(0.0))
        .unwrap();
    cal.write(dir.path()).unwrap();
    let back = Calibration::read(dir.path()).unwrap().unwrap();
    // serde_json's float parsing may differ from the written value in the last bit.
    assert_eq!((back.samples, back.variance_scale.len()), (1, 2));
    for (a, b) in back.variance_scale.iter().zip(&cal.variance_scale) {
        assert!((a - b).abs() < 1e-12 * b);
    }
    let path = dir.path().join(FILE);
    assert!(back.check(&path, 2, 0.2).is_ok());
    assert!(back.check(&path, 3, 0.2).is_err());
    assert!(back.check(&path, 2, 0.1).is_err());
    let mut zero = back.clone();
    zero.variance_scale[1] = 0.0;
    let err = zero.check(&path, 2, 0.2).unwrap_err().to_string();
    assert!(err.contains("variance_scale[1]"), "{err}");
    std::fs::write(&path, "{\"method\": 1}").unwrap();
    let err = Calibration::read(dir.path()).unwrap_err().to_string();
    assert!(err.contains(FILE), "{err}");
}

#[test]
fn a_widening_resting_on_two_windows_is_not_applied_but_a_general_one_is() {
    // 998 calibrated windows and two 30 sigma out: the mean of d² says "double the
    // variance", but the estimate's standard error (sd(d²) / (2 sqrt n), about 0.64) does
    // not exclude 1.
    let draws = normals(17, 1000);
    let mut fit = CalibrationFit::new(1);
    for (i, d) in draws.iter().enumerate() {
        let truth = if i < 2 { [30.0, 0.0] } else { [d.0, d.1] };
        fit.add(&[unit(1.0)], &[truth]);
    }
    let ml = fit
        .finish("val", 0.2, ScaleRule::max_likelihood(0.0))
        .unwrap();
    assert!(ml.variance_scale[0] > 1.8, "{ml:?}");
    let rule = ScaleRule {
        law: CalibrationLaw::Gaussian,
        min_variance_scale: 0.0,
        confidence_z: 2.0,
    };
    let cautious = fit.finish("val", 0.2, rule).unwrap();
    assert_eq!(cautious.variance_scale[0], 1.0);
    assert_eq!(cautious.confidence_z, 2.0);
    // Every window twice as spread as predicted (true scale 4): the standard error is
    // about 0.13, so the scale is taken two of them below the estimate, well above 1.
    let mut fit = CalibrationFit::new(1);
    for d in &draws {
        fit.add(&[unit(0.5)], &[[d.0, d.1]]);
    }
    let ml = fit
        .finish("val", 0.2, ScaleRule::max_likelihood(0.0))
        .unwrap();
    let c = fit.finish("val", 0.2, rule).unwrap().variance_scale[0];
    let below = ml.variance_scale[0] - c;
    assert!((0.15..0.4).contains(&below) && c > 3.3, "{c} vs {ml:?}");
    // The scale chosen lies between 1 and the maximum-likelihood one, so the NLL on the
    // fitting windows is never above the uncalibrated NLL.
    let after = fit.finish("val", 0.2, rule).unwrap();
    assert!(after.nll_after[0] <= after.nll_before[0]);
}

#[test]
fn the_lower_bound_only_widens_and_never_raises_the_nll() {
    // Sigmas twice too wide at step 0, twice too narrow at step 1.
    let draws = normals(11, 20_000);
    let mut fit = CalibrationFit::new(2);
    for pair in draws.chunks_exact(2) {
        let truth = [[pair[0].0, pair[0].1], [pair[1].0, pair[1].1]];
        fit.add(&[unit(2.0), unit(0.5)], &truth);
    }
    let free = fit
        .finish("val", 0.2, ScaleRule::max_likelihood(0.0))
        .unwrap();
    let bounded = fit
        .finish("val", 0.2, ScaleRule::max_likelihood(1.0))
        .unwrap();
    assert!((free.variance_scale[0] - 0.25).abs() < 0.01, "{free:?}");
    assert_eq!(bounded.variance_scale[0], 1.0);
    assert!((bounded.variance_scale[1] - free.variance_scale[1]).abs() < 1e-12);
    assert!((bounded.nll_after[0] - bounded.nll_before[0]).abs() < 1e-12);
    for k in 0..2 {
        assert!(free.nll_after[k] <= bounded.nll_after[k] + 1e-12);
        assert!(bounded.nll_after[k] <= bounded.nll_before[k] + 1e-12);
    }
}
