//! Dumps, for every window of a split, the predicted Gaussians at all future steps, the true
//! positions and the OV's state at t0, as a little-endian f64 `.npy` array
//! `[windows, future_len, 7]` (`mu_x, mu_y, sigma_x, sigma_y, rho, true_x, true_y`, m, OV
//! frame) plus `[windows, 6]` of the OV's last history row, for offline calibration studies.
//!
//! `cargo run --release -p trajrisk-model --example calib_dump -- RUN CACHE SPLIT OUT_PREFIX [raw]`

use std::io::Write;
use std::path::PathBuf;

use trajrisk_data::Split;
use trajrisk_data::cache::SampleCache;
use trajrisk_model::inputs::SampleArrays;
use trajrisk_model::predictor::Predictor;

fn write_npy(path: &str, shape: &[usize], data: &[f64]) -> std::io::Result<()> {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let mut header = format!(
        "{{'descr': '<f8', 'fortran_order': False, 'shape': ({},), }}",
        dims.join(", ")
    );
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
    f.write_all(b"\x93NUMPY\x01\x00")?;
    f.write_all(&(header.len() as u16).to_le_bytes())?;
    f.write_all(header.as_bytes())?;
    for v in data {
        f.write_all(&v.to_le_bytes())?;
    }
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let (run, data) = (PathBuf::from(&args[1]), PathBuf::from(&args[2]));
    let split = match args[3].as_str() {
        "train" => Some(Split::Train),
        "val" => Some(Split::Val),
        "test" => Some(Split::Test),
        _ => None,
    };
    let out = &args[4];
    let raw = args.get(5).is_some_and(|a| a == "raw");
    let cache = SampleCache::open(&data)?;
    let arrays = SampleArrays::from_cache(&cache)?;
    let fut = arrays.fut.ok_or("the cache has no futures")?;
    let mut predictor = Predictor::load(&run, 256)?;
    if raw {
        predictor = predictor.with_calibration(None);
    }
    let indices = cache.indices(split)?;
    let (t, f) = (arrays.history_len, arrays.future_len);
    let preds = predictor.predict_indices(&arrays, &indices)?;
    let mut g = Vec::with_capacity(indices.len() * f * 7);
    let mut s = Vec::with_capacity(indices.len() * 6);
    for (p, &i) in preds.iter().zip(&indices) {
        for k in 0..f {
            let q = p.steps[k];
            g.extend([
                q.mu_x_m,
                q.mu_y_m,
                q.sigma_x_m,
                q.sigma_y_m,
                q.rho,
                fut[(i * f + k) * 2] as f64,
                fut[(i * f + k) * 2 + 1] as f64,
            ]);
        }
        let last = &arrays.ov_hist[(i * t + t - 1) * 6..(i * t + t) * 6];
        s.extend(last.iter().map(|&v| v as f64));
    }
    write_npy(&format!("{out}_g.npy"), &[indices.len(), f, 7], &g)?;
    write_npy(&format!("{out}_ov.npy"), &[indices.len(), 6], &s)?;
    println!("{} windows -> {out}_g.npy, {out}_ov.npy", indices.len());
    Ok(())
}
