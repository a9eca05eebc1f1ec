//! The CSP-GAN-LSTM trajectory predictor (paper section IV) on a hand-fused CPU engine.
//!
//! Layers are separate modules, each with its forward, backward and a finite-difference
//! gradient check: [`linear`], [`lstm`], [`conv`], [`attention`], [`head`]; [`loss`] holds the
//! RMSE and NLL losses, [`optim`] Adam and gradient clipping. Parameters of a model live in one
//! flat buffer ([`params`]) whose tensors are named like a PyTorch `state_dict`.
//!
//! [`model`] wires the layers into the network (eqs. 5-13) with every buffer in one workspace;
//! [`engine`] runs batches in fixed-size shards over rayon threads (results independent of the
//! thread count); [`train`] is the schedule (RMSE then NLL epochs, early stopping, atomic
//! checkpoints, bit-identical resume), over `run_dir` (the run directory's files) and `scoring`
//! (a split scored, the law fitted); [`predictor`] loads a run and predicts many targets in
//! one call, applying the per-step law of [`calibration`] (a Student t or scaled
//! Gaussian, fitted on the validation split after training); [`checkpoint`] reads and writes safetensors; [`bench`](mod@bench) measures the engine.
//!
//! Layers take plain slices and shapes and never allocate; a GPU backend would implement the
//! same forward/backward signatures over device buffers (none is built).

pub mod activation;
pub mod artefact;
pub mod attention;
pub mod bench;
pub mod calibration;
pub mod checkpoint;
pub mod config;
pub mod conv;
pub mod engine;
pub mod error;
pub mod gemm;
#[cfg(test)]
mod gradcheck;
pub mod head;
pub mod inputs;
pub mod linear;
pub mod loss;
pub mod lstm;
pub mod model;
pub mod optim;
pub mod params;
pub mod predictor;
mod run_dir;
mod scoring;
pub mod shipped;
pub mod synthetic;
pub mod train;
