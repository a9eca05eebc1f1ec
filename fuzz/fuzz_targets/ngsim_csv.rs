//! Fuzzes the NGSIM reader with the fuzz input as `trajectories.csv`.
#![no_main]

mod common;
mod ngsim_common;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    ngsim_common::run("trajectories.csv", data);
});
