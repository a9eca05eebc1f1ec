//! highD and NGSIM readers, smoothing, windows, neighbour slots, features, splits and the
//! on-disk sample cache.
//!
//! Readers convert every dataset quirk once (units, frame rates, box corners, image axes,
//! driving directions) into [`trajrisk_core::Recording`]s in the road frame; everything after
//! them is dataset-agnostic.

pub mod artefact;
mod assemble;
pub mod baseline;
pub mod cache;
pub mod causal;
pub mod commonroad;
pub mod config;
pub mod context;
pub mod error;
pub mod events;
pub mod filter;
pub mod highd;
pub mod io;
pub mod kalman;
pub mod manoeuvre;
pub mod neighbours;
pub mod ngsim;
pub mod prepare;
pub mod read;
pub mod roadframe;
pub mod samples;
pub mod split;
mod table;

pub use assemble::MAX_ROWS_PER_VEHICLE;
pub use config::{DataConfig, SplitKind};
pub use error::{DataError, Result};
pub use io::MAX_LINE_BYTES;
pub use split::Split;
