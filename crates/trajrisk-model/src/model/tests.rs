//! Gradient checks of the whole network, the inference path against the training forward,
//! parameter names, degenerate batches.

use super::*;
use crate::config::{Channels, Manoeuvres, TargetMode};
use crate::synthetic::OwnedSamples;

fn setup(channels: Channels, target: TargetMode) -> (CspGanLstm, OwnedSamples, Normalization) {
    setup_with(ModelConfig {
        channels,
        target,
        ..ModelConfig::tiny()
    })
}

fn setup_with(config: ModelConfig) -> (CspGanLstm, OwnedSamples, Normalization) {
    let model = CspGanLstm::new(&config);
    let mut samples = OwnedSamples::highway(3, config.history_len, config.future_len, 4);
    // Sample 2 has no SVs at all (a degenerate neighbourhood).
    for s in 0..SV_SLOTS {
        samples.sv_mask[2 * SV_SLOTS + s] = 0.0;
        for step in 0..config.history_len {
            samples.sv_hist_valid[(2 * SV_SLOTS + s) * config.history_len + step] = 0.0;
        }
    }
    // Three different manoeuvres (keep/normal, left/braking, right/normal), so every class's
    // code and every classifier row carries gradient.
    samples.manoeuvre.copy_from_slice(&[0, 0, 1, 1, 2, 0]);
    let mut norm = Normalization::fit(&samples.arrays(), &[0, 1, 2], &config);
    // Metre-sized target scales keep the NLL well conditioned for finite differences in
    // f32 (the synthetic lateral motion is a few centimetres).
    norm.target_scale_m = vec![[2.0, 0.5]; config.future_len];
    (model, samples, norm)
}

fn loss_of(
    model: &CspGanLstm,
    p: &[f32],
    norm: &Normalization,
    s: &OwnedSamples,
    kind: LossKind,
    ws: &mut Workspace,
) -> f64 {
    model.forward(p, norm, &s.arrays(), &[0, 1, 2], ws);
    let mut g = vec![0.0; model.num_params()];
    model.backward(p, &mut g, kind, 3, ws)
}

const SEED: u64 = 2;

fn gradient_check(channels: Channels, target: TargetMode, kind: LossKind) {
    gradient_check_of(
        ModelConfig {
            channels,
            target,
            ..ModelConfig::tiny()
        },
        kind,
    );
}

fn gradient_check_of(config: ModelConfig, kind: LossKind) {
    let channels = config.channels;
    let (model, samples, norm) = setup_with(config);
    // The seed is one whose LeakyReLU and max-pool inputs sit clear of their kinks (finite
    // differences across a kink disagree with any gradient; seeds 1 and 5 have one, with
    // numerics that swing with the step size; 2 and 3 have none).
    let mut params = model.init_params(SEED);
    let mut ws = model.workspace(3);
    model.forward(&params, &norm, &samples.arrays(), &[0, 1, 2], &mut ws);
    let mut grads = vec![0.0; model.num_params()];
    let value = model.backward(&params, &mut grads, kind, 3, &mut ws);
    assert!(value.is_finite());
    let mut ws2 = model.workspace(3);
    // Every tensor, a few coordinates each.
    for spec in model.tensor_specs().to_vec() {
        let stride = (spec.len() / 5).max(1);
        for i in (spec.offset..spec.offset + spec.len()).step_by(stride) {
            // f32 rounding favours a large step, LeakyReLU and max-pool kinks a small one:
            // accept the coordinate when any of the steps agrees with the analytic value.
            let a = grads[i] as f64;
            let orig = params[i];
            let mut numerics = Vec::new();
            for eps in [3e-3f32, 1e-2, 1e-3, 3e-4] {
                params[i] = orig + eps;
                let plus = loss_of(&model, &params, &norm, &samples, kind, &mut ws2);
                params[i] = orig - eps;
                let minus = loss_of(&model, &params, &norm, &samples, kind, &mut ws2);
                params[i] = orig;
                let numeric = (plus - minus) / (2.0 * eps as f64);
                numerics.push(numeric);
                if (a - numeric).abs() <= 2e-2 * a.abs().max(numeric.abs()) + 1e-3 {
                    break;
                }
            }
            let last = numerics.last().copied().unwrap_or(f64::NAN);
            assert!(
                (a - last).abs() <= 2e-2 * a.abs().max(last.abs()) + 1e-3,
                "{channels:?} {kind:?} {}[{}]: analytic {a:.5e} numeric {numerics:?}",
                spec.name,
                i - spec.offset
            );
        }
    }
}

#[test]
fn full_model_gradients_nll() {
    gradient_check(Channels::All, TargetMode::CvResidual, LossKind::Nll);
}

#[test]
fn full_model_gradients_rmse() {
    gradient_check(Channels::All, TargetMode::Position, LossKind::Rmse);
}

#[test]
fn channel_subsets_gradients() {
    gradient_check(Channels::One, TargetMode::Position, LossKind::Nll);
    gradient_check(Channels::OneTwo, TargetMode::Position, LossKind::Nll);
    gradient_check(Channels::OneThree, TargetMode::CvResidual, LossKind::Nll);
}

fn with_modes() -> ModelConfig {
    ModelConfig {
        target: TargetMode::CvResidual,
        manoeuvres: Manoeuvres::LateralLongitudinal,
        ..ModelConfig::tiny()
    }
}

#[test]
fn manoeuvre_head_gradients() {
    gradient_check_of(with_modes(), LossKind::Nll);
    gradient_check_of(
        ModelConfig {
            target: TargetMode::Position,
            ..with_modes()
        },
        LossKind::Rmse,
    );
}

#[test]
fn each_mode_decodes_as_a_unimodal_network_whose_decoder_bias_holds_the_code() {
    // Oracle: the decoder's input projection of [ctx, one-hot lat, one-hot lon] is that of
    // ctx plus the two code columns of W_ih, so a network without the head, given the same
    // weights and those columns added to its input bias, decodes the mode's path.
    let (model, samples, norm) = setup_with(with_modes());
    let params = model.init_params(5);
    let plain_config = ModelConfig {
        manoeuvres: Manoeuvres::None,
        ..with_modes()
    };
    let plain = CspGanLstm::new(&plain_config);
    let spec = |m: &CspGanLstm, name: &str| {
        m.tensor_specs()
            .iter()
            .find(|s| s.name == name)
            .unwrap()
            .clone()
    };
    let mut ws = model.workspace(3);
    model.forward_inference(&params, &norm, &samples.arrays(), &[0, 1, 2], &mut ws);
    assert_eq!(CspGanLstm::decoded_modes(&ws), 6);
    let ctx = model.context_size();
    let w_ih = spec(&model, "dec.weight_ih_l0");
    let gates = w_ih.shape[0];
    for mode in 0..6 {
        let (lat, lon) = (mode % 3, mode / 3);
        let mut p = vec![0.0; plain.num_params()];
        for s in plain.tensor_specs() {
            let from = spec(&model, &s.name);
            if s.name == "dec.weight_ih_l0" {
                for g in 0..gates {
                    p[s.offset + g * ctx..s.offset + (g + 1) * ctx].copy_from_slice(
                        &params[from.offset + g * (ctx + 5)..from.offset + g * (ctx + 5) + ctx],
                    );
                }
            } else {
                p[s.offset..s.offset + s.len()]
                    .copy_from_slice(&params[from.offset..from.offset + from.len()]);
            }
            if s.name == "dec.bias_ih_l0" {
                for g in 0..gates {
                    let row = w_ih.offset + g * (ctx + 5);
                    p[s.offset + g] += params[row + ctx + lat] + params[row + ctx + 3 + lon];
                }
            }
        }
        let mut pws = plain.workspace(3);
        plain.forward_inference(&p, &norm, &samples.arrays(), &[0, 1, 2], &mut pws);
        for row in 0..3 {
            for k in 0..plain_config.future_len {
                let (a, b) = (
                    model.mode_gaussian(&ws, row, mode, k),
                    plain.gaussian(&pws, row, k),
                );
                for (x, y) in [
                    (a.mu_x_m, b.mu_x_m),
                    (a.mu_y_m, b.mu_y_m),
                    (a.sigma_x_m, b.sigma_x_m),
                    (a.rho, b.rho),
                ] {
                    assert!(
                        (x - y).abs() <= 1e-5 * x.abs().max(1.0),
                        "mode {mode}: {x} vs {y}"
                    );
                }
            }
        }
    }
    // Probabilities: each row's six sum to 1; the training pass decodes the true mode.
    let mut teacher = model.workspace(3);
    model.forward(&params, &norm, &samples.arrays(), &[0, 1, 2], &mut teacher);
    for row in 0..3 {
        let total: f64 = (0..6).map(|m| model.mode_probability(&ws, row, m)).sum();
        assert!((total - 1.0).abs() < 1e-6, "{total}");
        let (lat, lon) = (samples.manoeuvre[2 * row], samples.manoeuvre[2 * row + 1]);
        let mode = usize::from(lon) * 3 + usize::from(lat);
        let (a, b) = (
            model.mode_gaussian(&ws, row, mode, 2),
            model.gaussian(&teacher, row, 2),
        );
        assert!((a.mu_y_m - b.mu_y_m).abs() < 1e-6 && (a.sigma_y_m - b.sigma_y_m).abs() < 1e-6);
    }
}

#[test]
fn decoding_only_the_probable_modes_gives_those_modes_as_decoding_all_does() {
    // Oracle: the pass that decodes every mode. A threshold between the rows' mode
    // probabilities decodes the modes above it and each row's most probable one, with the
    // same Gaussians (the decoder's rows are independent); infinity decodes the most probable
    // alone.
    let (model, samples, norm) = setup_with(with_modes());
    let params = model.init_params(5);
    let mut all = model.workspace(3);
    model.forward_inference(&params, &norm, &samples.arrays(), &[0, 1, 2], &mut all);
    let mut p: Vec<f64> = (0..3)
        .flat_map(|r| (0..6).map(move |m| (r, m)))
        .map(|(r, m)| model.mode_probability(&all, r, m))
        .collect();
    p.sort_by(f64::total_cmp);
    for threshold in [p[9], p[14], f64::INFINITY] {
        let mut some = model.workspace(3);
        some.decode_modes_above(threshold);
        model.forward_inference(&params, &norm, &samples.arrays(), &[0, 1, 2], &mut some);
        let mut decoded = 0;
        for row in 0..3 {
            let best = model.most_probable_mode(&all, row);
            assert_eq!(model.most_probable_mode(&some, row), best);
            for mode in 0..6 {
                let probability = model.mode_probability(&all, row, mode);
                assert_eq!(model.mode_probability(&some, row, mode), probability);
                let expected = probability >= threshold || mode == best;
                assert_eq!(CspGanLstm::is_decoded(&some, row, mode), expected);
                if !expected {
                    continue;
                }
                decoded += 1;
                for k in 0..model.config.future_len {
                    let (a, b) = (
                        model.mode_gaussian(&some, row, mode, k),
                        model.mode_gaussian(&all, row, mode, k),
                    );
                    for (x, y) in [
                        (a.mu_x_m, b.mu_x_m),
                        (a.mu_y_m, b.mu_y_m),
                        (a.sigma_x_m, b.sigma_x_m),
                        (a.sigma_y_m, b.sigma_y_m),
                        (a.rho, b.rho),
                    ] {
                        assert!((x - y).abs() <= 1e-6 * x.abs().max(1.0), "{x} vs {y}");
                    }
                }
            }
        }
        assert!((3..18).contains(&decoded), "{decoded}");
    }
}

#[test]
fn inference_over_present_slots_only_gives_the_training_forward_outputs() {
    // The oracle is the training forward, which encodes all eleven slots. Sample 0 keeps
    // its neighbours, sample 1 loses every other slot, sample 2 has none.
    for channels in [Channels::All, Channels::OneTwo, Channels::OneThree] {
        let (model, mut samples, norm) = setup(channels, TargetMode::CvResidual);
        for slot in (0..SV_SLOTS).step_by(2) {
            samples.sv_mask[SV_SLOTS + slot] = 0.0;
        }
        let params = model.init_params(9);
        let mut full = model.workspace(3);
        let mut compact = model.workspace(3);
        model.forward(&params, &norm, &samples.arrays(), &[0, 1, 2], &mut full);
        model.forward_inference(&params, &norm, &samples.arrays(), &[0, 1, 2], &mut compact);
        let n = model.config.future_len * 3 * OUT_COLS;
        for (a, b) in full.out[..n].iter().zip(&compact.out[..n]) {
            assert!(
                (a - b).abs() <= 1e-6 * a.abs().max(1.0),
                "{channels:?}: {a} vs {b}"
            );
        }
        // The compact pass encoded the occupied slots, some but not all of the 33.
        let occupied = samples.sv_mask[..3 * SV_SLOTS]
            .iter()
            .filter(|&&m| m > 0.5)
            .count();
        assert_eq!(compact.present.len(), occupied);
        assert!(occupied > 0 && occupied < 3 * SV_SLOTS, "{occupied}");
    }
}

#[test]
fn parameter_names_mirror_a_state_dict() {
    let model = CspGanLstm::new(&ModelConfig::default());
    let names: Vec<&str> = model
        .tensor_specs()
        .iter()
        .map(|s| s.name.as_str())
        .collect();
    for want in [
        "ov_emb.weight",
        "sv_enc.weight_hh_l0",
        "soc_conv1.weight",
        "gat_proj.weight",
        "dec.bias_ih_l0",
        "op.weight",
    ] {
        assert!(names.contains(&want), "missing {want}");
    }
    let conv1 = model
        .tensor_specs()
        .iter()
        .find(|s| s.name == "soc_conv1.weight")
        .unwrap();
    assert_eq!(conv1.shape, vec![64, 64, 2, 2]);
    // ch1 32 + ch2 16 channels x 2 pooled rows + ch3 32.
    assert_eq!(model.context_size(), 96);
}

#[test]
fn degenerate_batch_stays_finite() {
    // No SVs anywhere and zero motion.
    let config = ModelConfig::tiny();
    let model = CspGanLstm::new(&config);
    let mut s = OwnedSamples::highway(4, config.history_len, config.future_len, 9);
    s.ov_hist.fill(0.0);
    s.sv_hist.fill(0.0);
    s.sv_mask.fill(0.0);
    s.sv_hist_valid.fill(0.0);
    s.fut.fill(0.0);
    let norm = Normalization::fit(&s.arrays(), &[0, 1, 2, 3], &config);
    let params = model.init_params(3);
    let mut ws = model.workspace(4);
    for kind in [LossKind::Rmse, LossKind::Nll] {
        model.forward(&params, &norm, &s.arrays(), &[0, 1, 2, 3], &mut ws);
        let mut g = vec![0.0; model.num_params()];
        let v = model.backward(&params, &mut g, kind, 4, &mut ws);
        assert!(v.is_finite() && g.iter().all(|x| x.is_finite()), "{kind:?}");
    }
}
