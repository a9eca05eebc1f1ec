//! The presentation half of the `trajrisk` binary: what the subcommands draw and print. What
//! they compute is the `trajrisk` library (the application layer the Python module uses too),
//! so no subcommand imports another and `demo` calls the same functions as the commands it
//! strings together.
//!
//! - [`assessment`]: one recorded scene predicted, assessed and written (figure and JSON);
//! - [`report`]: every plain-text, Markdown and HTML table and report;
//! - [`figures`]: every figure; [`plot`]: the drawing primitives under them.
//!
//! The binary keeps only argument parsing (`cli.rs`, which also converts clap's types into the
//! libraries' in one place) and one file per subcommand (`commands/`).

pub mod assessment;
pub mod figures;
pub mod plot;
pub mod report;
