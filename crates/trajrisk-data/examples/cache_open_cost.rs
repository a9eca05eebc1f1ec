//! What checking a cache costs on open: the xxh3-128 of its samples file and the whole
//! `SampleCache::open` (size, checksum and value checks), medians of 7 with the page cache warm.
//!
//! `cargo run --release -p trajrisk-data --example cache_open_cost -- CACHE_DIR`

use std::path::PathBuf;
use std::time::Instant;

use trajrisk_data::cache::{SAMPLES_FILE, SampleCache};

fn median_s(
    f: &dyn Fn() -> Result<(), Box<dyn std::error::Error>>,
) -> Result<f64, Box<dyn std::error::Error>> {
    let mut times = Vec::with_capacity(7);
    for _ in 0..7 {
        let start = Instant::now();
        f()?;
        times.push(start.elapsed().as_secs_f64());
    }
    times.sort_by(f64::total_cmp);
    Ok(times[3])
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let Some(dir) = std::env::args().nth(1).map(PathBuf::from) else {
        return Err("usage: cache_open_cost CACHE_DIR".into());
    };
    let bytes = std::fs::read(dir.join(SAMPLES_FILE))?;
    let mb = bytes.len() as f64 / 1e6;
    let hash = median_s(&|| {
        std::hint::black_box(trajrisk_data::artefact::checksum(&bytes));
        Ok(())
    })?;
    let open = median_s(&|| {
        std::hint::black_box(SampleCache::open(&dir)?);
        Ok(())
    })?;
    println!(
        "{mb:.1} MB: xxh3-128 {:.1} ms ({:.1} GB/s); open with checksum and value checks {:.1} ms (page cache warm)",
        hash * 1e3,
        mb / 1e3 / hash,
        open * 1e3
    );
    Ok(())
}
