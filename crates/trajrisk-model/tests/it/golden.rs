//! The Rust forward pass and losses against the PyTorch reference
//! (`scripts/reference_model.py golden`, float64), on the tiny batch committed in
//! `testdata/golden/`: outputs to 1e-4, losses to 1e-5 relative.

use std::path::PathBuf;

use safetensors::SafeTensors;
use trajrisk_model::checkpoint::Loaded;
use trajrisk_model::config::{ModelConfig, SV_SLOTS};
use trajrisk_model::inputs::{Normalization, SampleArrays};
use trajrisk_model::model::{CspGanLstm, LossKind};

fn golden_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../testdata/golden/csp_gan_lstm_small.safetensors")
}

fn f32s(st: &SafeTensors<'_>, name: &str) -> Vec<f32> {
    let t = st.tensor(name).unwrap();
    assert_eq!(t.dtype(), safetensors::Dtype::F32, "{name}");
    t.data()
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect()
}

fn f64s(st: &SafeTensors<'_>, name: &str) -> Vec<f64> {
    let t = st.tensor(name).unwrap();
    assert_eq!(t.dtype(), safetensors::Dtype::F64, "{name}");
    t.data()
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
        .collect()
}

#[test]
fn forward_and_losses_match_pytorch() {
    let bytes = std::fs::read(golden_path()).unwrap();
    let st = SafeTensors::deserialize(&bytes).unwrap();
    let (_, meta) = SafeTensors::read_metadata(&bytes).unwrap();
    let meta = meta.metadata().clone().unwrap();
    let config: ModelConfig = serde_json::from_str(&meta["config"]).unwrap();
    let losses: serde_json::Value = serde_json::from_str(&meta["losses"]).unwrap();
    let model = CspGanLstm::new(&config);
    let mut params = vec![0.0; model.num_params()];
    Loaded::read(&golden_path())
        .unwrap()
        .fill(model.tensor_specs(), "param.", &mut params)
        .unwrap();

    let (ov, sv, mask, valid, fut) = (
        f32s(&st, "ov_hist"),
        f32s(&st, "sv_hist"),
        f32s(&st, "sv_mask"),
        f32s(&st, "sv_hist_valid"),
        f32s(&st, "fut"),
    );
    let n = mask.len() / SV_SLOTS;
    let arrays = SampleArrays {
        n,
        protocol: config.protocol(),
        ov_hist: &ov,
        sv_hist: &sv,
        sv_mask: &mask,
        sv_hist_valid: &valid,
        fut: Some(&fut),
        manoeuvre: None,
    };
    arrays.validate().unwrap();
    let scale = f32s(&st, "norm.target_scale_m");
    let norm = Normalization {
        ov_mean: f32s(&st, "norm.ov_mean"),
        ov_std: f32s(&st, "norm.ov_std"),
        sv_mean: f32s(&st, "norm.sv_mean"),
        sv_std: f32s(&st, "norm.sv_std"),
        target: config.target,
        target_scale_m: scale.chunks_exact(2).map(|c| [c[0], c[1]]).collect(),
    };
    let mut ws = model.workspace(n);
    let idx: Vec<usize> = (0..n).collect();
    model.forward(&params, &norm, &arrays, &idx, &mut ws);
    let want = f64s(&st, "out");
    assert_eq!(want.len(), config.future_len * n * 5);
    let mut worst = 0.0f64;
    for (got, want) in ws.out.iter().zip(&want) {
        worst = worst.max((*got as f64 - want).abs());
    }
    eprintln!("largest output difference {worst:e}");
    assert!(worst < 1e-4, "largest output difference {worst:e}");
    for (kind, key) in [(LossKind::Rmse, "rmse"), (LossKind::Nll, "nll")] {
        let want = losses[key].as_f64().unwrap();
        let got = model.loss(kind, n, &mut ws);
        let rel = ((got - want) / want).abs();
        eprintln!("{key}: rust {got} vs torch {want} (relative {rel:e})");
        assert!(
            rel < 1e-5,
            "{key}: rust {got} vs torch {want} (relative {rel:e})"
        );
    }
}
