//! The library half of the `trajrisk` binary: everything the subcommands share, so that no
//! subcommand imports another, `demo` calls the same functions as the commands it strings
//! together, and benchmarks, tests and the Python bindings can call them too.
//!
//! - [`pipeline`]: one recorded scene, where data, model and risk meet (context, batched
//!   prediction, risk scene, mean and uncertainty-aware risk);
//! - [`assessment`]: that scene predicted, assessed and written (figure and JSON);
//! - [`runs`]: thread pool, caches, run configurations, predictors, the one training call and
//!   the one scoring call, where the shipped model lives;
//! - [`config`]: run configurations (one TOML file, a table per crate);
//! - [`decision`]: the decision of a risk assessment as typed JSON;
//! - [`report`]: every plain-text, Markdown and HTML table and report;
//! - [`figures`]: every figure; [`plot`]: the drawing primitives under them;
//! - [`progress`]: progress bars and epoch lines, in one style.
//!
//! The binary keeps only argument parsing (`cli.rs`, which also converts clap's types into the
//! libraries' in one place) and one file per subcommand (`commands/`).

pub mod assessment;
pub mod config;
pub mod decision;
pub mod figures;
pub mod pipeline;
pub mod plot;
pub mod progress;
pub mod report;
pub mod runs;
