//! `trajrisk train`: train the CSP-GAN-LSTM on a sample cache into a run directory.

use anyhow::Result;
use trajrisk::config::RunFile;
use trajrisk::runs::{open_cache, train_on_cache};
use trajrisk_cli::figures::write_learning_curve;
use trajrisk_model::train;

use crate::cli::TrainArgs;

pub fn run(args: &TrainArgs) -> Result<()> {
    let file = RunFile::load(args.config.as_deref())?;
    let cache = open_cache(&args.data)?;
    let config = file.run_config(cache.protocol());
    let summary = train_on_cache(
        &cache,
        &args.out,
        &config,
        args.resume,
        args.init.as_deref(),
        args.threads,
        args.quiet,
    )?;
    write_learning_curve(&args.out)?;
    if summary.unlabelled != [0, 0] {
        eprintln!(
            "left out {} training and {} validation windows whose manoeuvre could not be \
             labelled (no lane at t0 or at a window end)",
            summary.unlabelled[0], summary.unlabelled[1]
        );
    }
    eprintln!(
        "trained {} epochs; best validation loss {:.4}; weights in {}",
        summary.epochs,
        summary.best_val,
        args.out.join(train::files::WEIGHTS).display()
    );
    Ok(())
}
