//! Records the checksums of files of a run directory in its `checksums.json` (what `train` and
//! `calibrate` do for the files they write), e.g. after copying a run into `models/NAME`.
//!
//! `cargo run --release -p trajrisk-model --example record_checksums -- RUN FILE...`

use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some((run, names)) = args.split_first() else {
        return Err("usage: record_checksums RUN FILE...".into());
    };
    let names: Vec<&str> = names.iter().map(String::as_str).collect();
    trajrisk_model::artefact::record_files(&PathBuf::from(run), &names)?;
    Ok(())
}
