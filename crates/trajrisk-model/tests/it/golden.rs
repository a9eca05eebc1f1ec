//! The Rust forward pass and losses against the PyTorch reference
//! (`scripts/reference_model.py golden`, float64), on the tiny batch committed in
//! `testdata/golden/`: the paper's network (outputs to 1e-4, losses to 1e-5 relative) and the
//! network with the manoeuvre head (the true manoeuvre's outputs and every mode's to 1e-5 of
//! `max(1, |value|)`, the class probabilities to 1e-6, the losses with both cross-entropies to
//! 1e-5 relative).

use safetensors::SafeTensors;
use trajrisk_model::checkpoint::Loaded;
use trajrisk_model::config::{ModelConfig, SV_SLOTS};
use trajrisk_model::inputs::{Normalization, SampleArrays};
use trajrisk_model::model::{CspGanLstm, LossKind};

use crate::{f32_values, testdata};

fn f32s(st: &SafeTensors<'_>, name: &str) -> Vec<f32> {
    let t = st.tensor(name).unwrap();
    assert_eq!(t.dtype(), safetensors::Dtype::F32, "{name}");
    f32_values(t.data())
}

/// A golden file's network, weights, batch and normalisation.
struct Golden {
    bytes: Vec<u8>,
    config: ModelConfig,
    losses: serde_json::Value,
    model: CspGanLstm,
    params: Vec<f32>,
    inputs: [Vec<f32>; 5],
    manoeuvre: Option<Vec<u8>>,
    norm: Normalization,
}

impl Golden {
    fn read(name: &str) -> Self {
        let path = testdata("golden").join(name);
        let bytes = std::fs::read(&path).unwrap();
        let st = SafeTensors::deserialize(&bytes).unwrap();
        let (_, meta) = SafeTensors::read_metadata(&bytes).unwrap();
        let meta = meta.metadata().clone().unwrap();
        let mut config: ModelConfig = serde_json::from_str(&meta["config"]).unwrap();
        // The reference has no sigma floor.
        config.min_sigma_m = 0.0;
        let losses: serde_json::Value = serde_json::from_str(&meta["losses"]).unwrap();
        let model = CspGanLstm::new(&config);
        let mut params = vec![0.0; model.num_params()];
        Loaded::read(&path)
            .unwrap()
            .fill(model.tensor_specs(), "param.", &mut params)
            .unwrap();
        let inputs =
            ["ov_hist", "sv_hist", "sv_mask", "sv_hist_valid", "fut"].map(|k| f32s(&st, k));
        let manoeuvre = st.tensor("manoeuvre").ok().map(|t| {
            assert_eq!(t.dtype(), safetensors::Dtype::U8);
            t.data().to_vec()
        });
        let scale = f32s(&st, "norm.target_scale_m");
        let norm = Normalization {
            ov_mean: f32s(&st, "norm.ov_mean"),
            ov_std: f32s(&st, "norm.ov_std"),
            sv_mean: f32s(&st, "norm.sv_mean"),
            sv_std: f32s(&st, "norm.sv_std"),
            target: config.target,
            target_scale_m: scale.chunks_exact(2).map(|c| [c[0], c[1]]).collect(),
        };
        drop(st);
        Self {
            bytes,
            config,
            losses,
            model,
            params,
            inputs,
            manoeuvre,
            norm,
        }
    }

    fn arrays(&self) -> SampleArrays<'_> {
        let [ov, sv, mask, valid, fut] = &self.inputs;
        let arrays = SampleArrays {
            n: mask.len() / SV_SLOTS,
            protocol: self.config.protocol(),
            ov_hist: ov,
            sv_hist: sv,
            sv_mask: mask,
            sv_hist_valid: valid,
            fut: Some(fut),
            manoeuvre: self.manoeuvre.as_deref(),
        };
        arrays.validate().unwrap();
        arrays
    }

    /// The `f64` tensor `name` of the golden file.
    fn f64s(&self, name: &str) -> Vec<f64> {
        let st = SafeTensors::deserialize(&self.bytes).unwrap();
        let t = st.tensor(name).unwrap();
        assert_eq!(t.dtype(), safetensors::Dtype::F64, "{name}");
        t.data()
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
            .collect()
    }

    fn loss(&self, key: &str) -> f64 {
        self.losses[key].as_f64().unwrap()
    }
}

fn largest_difference(got: &[f32], want: &[f64]) -> f64 {
    assert_eq!(got.len(), want.len());
    got.iter()
        .zip(want)
        .map(|(g, w)| (f64::from(*g) - w).abs())
        .fold(0.0, f64::max)
}

/// The largest difference relative to `max(1, |want|)`: an f32 forward pass carries about
/// 1e-7 of a value's size, so metre-sized positions are compared relatively.
fn largest_scaled_difference(got: &[f32], want: &[f64]) -> f64 {
    assert_eq!(got.len(), want.len());
    got.iter()
        .zip(want)
        .map(|(g, w)| (f64::from(*g) - w).abs() / w.abs().max(1.0))
        .fold(0.0, f64::max)
}

fn assert_relative(key: &str, got: f64, want: f64) {
    let rel = ((got - want) / want).abs();
    eprintln!("{key}: rust {got} vs torch {want} (relative {rel:e})");
    assert!(
        rel < 1e-5,
        "{key}: rust {got} vs torch {want} (relative {rel:e})"
    );
}

#[test]
fn forward_and_losses_match_pytorch() {
    let g = Golden::read("csp_gan_lstm_small.safetensors");
    let arrays = g.arrays();
    let n = arrays.n;
    let mut ws = g.model.workspace(n);
    let idx: Vec<usize> = (0..n).collect();
    g.model.forward(&g.params, &g.norm, &arrays, &idx, &mut ws);
    let want = g.f64s("out");
    assert_eq!(want.len(), g.config.future_len * n * 5);
    let worst = largest_difference(&ws.out[..want.len()], &want);
    eprintln!("largest output difference {worst:e}");
    assert!(worst < 1e-4, "largest output difference {worst:e}");
    for (kind, key) in [(LossKind::Rmse, "rmse"), (LossKind::Nll, "nll")] {
        assert_relative(key, g.model.loss(kind, n, &mut ws), g.loss(key));
    }
}

#[test]
fn manoeuvre_head_matches_pytorch() {
    let g = Golden::read("csp_gan_lstm_modes_small.safetensors");
    assert_eq!(g.model.modes(), 6);
    let arrays = g.arrays();
    let (n, f) = (arrays.n, g.config.future_len);
    let idx: Vec<usize> = (0..n).collect();
    // Training's pass: the decoder conditioned on each sample's manoeuvre.
    let mut ws = g.model.workspace(n);
    g.model.forward(&g.params, &g.norm, &arrays, &idx, &mut ws);
    let want = g.f64s("out");
    let worst = largest_scaled_difference(&ws.out[..f * n * 5], &want);
    eprintln!("true manoeuvre: largest output difference {worst:e}");
    assert!(
        worst < 1e-5,
        "true manoeuvre: largest output difference {worst:e}"
    );
    for (kind, key) in [(LossKind::Rmse, "total_rmse"), (LossKind::Nll, "total_nll")] {
        assert_relative(key, g.model.loss(kind, n, &mut ws), g.loss(key));
    }
    // Inference: every mode, [mode, step, sample, 5] in the reference, mode-major rows of
    // each step here.
    let mut all = g.model.workspace(n);
    g.model
        .forward_inference(&g.params, &g.norm, &arrays, &idx, &mut all);
    assert_eq!(CspGanLstm::decoded_modes(&all), 6);
    let want = g.f64s("out_modes");
    let mut got = Vec::with_capacity(want.len());
    for m in 0..6 {
        for k in 0..f {
            for r in 0..n {
                let row = k * 6 * n + m * n + r;
                got.extend_from_slice(&all.out[row * 5..(row + 1) * 5]);
            }
        }
    }
    let worst = largest_scaled_difference(&got, &want);
    eprintln!("all modes: largest output difference {worst:e}");
    assert!(
        worst < 1e-5,
        "all modes: largest output difference {worst:e}"
    );
    let (lat, lon) = (g.f64s("lat_prob"), g.f64s("lon_prob"));
    for r in 0..n {
        let (pl, pg) = g.model.class_probabilities(&all, r);
        assert!(largest_difference(pl, &lat[r * 3..(r + 1) * 3]) < 1e-6);
        assert!(largest_difference(pg, &lon[r * 2..(r + 1) * 2]) < 1e-6);
    }
}
