//! Where do the predicted sigmas go wrong? Loads a run and a sample cache and prints, per
//! horizon, quantiles of the squared Mahalanobis distance d² of the truth, of sigma and of the
//! error, and how much of the mean NLL the worst 1 % of windows carry.
//!
//! `cargo run --release -p trajrisk-model --example sigma_probe -- RUN CACHE [train|val|test|all] [raw]`
//! (`raw`: ignore the run's calibration.json). With `SIGMA_PROBE_NPY=PREFIX` it also writes,
//! for offline calibration studies (`scripts/calibration_study.py`), `PREFIX_g.npy`: every
//! window's Gaussians and true positions at every future step, little-endian f64
//! `[windows, future_len, 7]` (`mu_x, mu_y, sigma_x, sigma_y, rho, true_x, true_y`, m, OV
//! frame), and `PREFIX_ov.npy`: the OV's last history row, `[windows, 6]`.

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

fn quantile(sorted: &[f64], q: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let (run, data) = (PathBuf::from(&args[1]), PathBuf::from(&args[2]));
    let split = match args.get(3).map(String::as_str) {
        Some("train") => Some(Split::Train),
        Some("val") => Some(Split::Val),
        Some("all") => None,
        _ => Some(Split::Test),
    };
    let raw = args.get(4).is_some_and(|a| a == "raw");
    // Optional: per-window CSV of the Gaussians and errors at the horizons.
    let dump = std::env::var_os("SIGMA_PROBE_DUMP").map(PathBuf::from);
    let npy = std::env::var("SIGMA_PROBE_NPY").ok();
    let cache = SampleCache::open(&data)?;
    let arrays = SampleArrays::from_cache(&cache)?;
    let fut = arrays.fut.ok_or("the cache has no futures")?;
    let mut predictor = Predictor::load(&run, 256)?;
    if raw {
        predictor = predictor.with_calibration(None);
    }
    let indices = cache.indices(split)?;
    let f = arrays.protocol.future_len;
    let step_s = predictor.config.model.step_s;
    let preds = predictor.predict_indices(&arrays, &indices)?;
    if let Some(out) = &npy {
        let t = arrays.protocol.history_len;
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
    }
    if let Some(path) = &dump {
        let mut csv = String::from("window,step,sx,sy,rho,ex,ey\n");
        for (p, &i) in preds.iter().zip(&indices) {
            for k in [4usize, 9, 14, 19, 24].into_iter().filter(|k| *k < f) {
                let g = p.steps[k];
                let (tx, ty) = (fut[(i * f + k) * 2] as f64, fut[(i * f + k) * 2 + 1] as f64);
                csv.push_str(&format!(
                    "{i},{k},{},{},{},{},{}\n",
                    g.sigma_x_m,
                    g.sigma_y_m,
                    g.rho,
                    tx - g.mu_x_m,
                    ty - g.mu_y_m
                ));
            }
        }
        std::fs::write(path, csv)?;
    }
    println!(
        "{} windows; calibration: {}",
        indices.len(),
        predictor.calibration().is_some()
    );
    println!(
        "h_s  d2: p50 p90 p99 max | sx_m p10 p50 p90 | sy_m p50 | err_m p50 p90 | mean NLL, share of worst 1 %"
    );
    for k in [4usize, 9, 14, 19, 24].into_iter().filter(|k| *k < f) {
        let mut d2 = Vec::new();
        let mut sx = Vec::new();
        let mut sy = Vec::new();
        let mut err = Vec::new();
        let mut nll = Vec::new();
        for (p, &i) in preds.iter().zip(&indices) {
            let g = p.steps[k];
            let (tx, ty) = (fut[(i * f + k) * 2] as f64, fut[(i * f + k) * 2 + 1] as f64);
            d2.push(g.mahalanobis_sq(tx, ty));
            sx.push(g.sigma_x_m);
            sy.push(g.sigma_y_m);
            err.push(((g.mu_x_m - tx).powi(2) + (g.mu_y_m - ty).powi(2)).sqrt());
            nll.push(g.nll(tx, ty));
        }
        for v in [&mut d2, &mut sx, &mut sy, &mut err, &mut nll] {
            v.sort_by(f64::total_cmp);
        }
        let total: f64 = nll.iter().sum();
        let worst: f64 = nll[nll.len() - nll.len().div_ceil(100)..].iter().sum();
        let mean = total / nll.len() as f64;
        let median_part = nll[..nll.len() - nll.len().div_ceil(100)]
            .iter()
            .sum::<f64>()
            / (nll.len() - nll.len().div_ceil(100)) as f64;
        println!(
            "{:.0}  {:.2} {:.1} {:.0} {:.0} | {:.3} {:.3} {:.3} | {:.3} | {:.3} {:.3} | {:.2} (without worst 1 %: {:.2}; worst 1 % sum {:.0} of {:.0})",
            (k + 1) as f64 * step_s,
            quantile(&d2, 0.5),
            quantile(&d2, 0.9),
            quantile(&d2, 0.99),
            d2[d2.len() - 1],
            quantile(&sx, 0.1),
            quantile(&sx, 0.5),
            quantile(&sx, 0.9),
            quantile(&sy, 0.5),
            quantile(&err, 0.5),
            quantile(&err, 0.9),
            mean,
            median_part,
            worst,
            total
        );
    }
    Ok(())
}
