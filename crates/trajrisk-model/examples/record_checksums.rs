//! Records the checksums of files of a run directory in its `checksums.json` (what `train` and
//! `calibrate` do for the files they write), e.g. after copying a run into `models/NAME` or
//! editing one of its files by hand.
//!
//! `cargo run --release -p trajrisk-model --example record_checksums -- RUN [FILE...]`
//!
//! Without FILE, the run's configuration, normalisation, weights and checkpoint (those present)
//! are recorded; then the run is loaded as `eval` and `assess` load it, so that a file that
//! still disagrees with its record, or a run that does not load, is reported here.

use std::path::PathBuf;

use trajrisk_model::predictor::Predictor;
use trajrisk_model::train::files;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some((run, names)) = args.split_first() else {
        return Err("usage: record_checksums RUN [FILE...]".into());
    };
    let run = PathBuf::from(run);
    let names: Vec<&str> = if names.is_empty() {
        [
            files::CONFIG,
            files::NORMALIZATION,
            files::WEIGHTS,
            files::CHECKPOINT,
        ]
        .into_iter()
        .filter(|n| run.join(n).is_file())
        .collect()
    } else {
        names.iter().map(String::as_str).collect()
    };
    trajrisk_model::artefact::record_files(&run, &names)?;
    println!("recorded {} in {}", names.join(", "), run.display());
    if run.join(files::WEIGHTS).is_file() {
        Predictor::load(&run, 4)?;
        println!("{} loads", run.display());
    }
    Ok(())
}
