//! Fuzzes the highD reader with the fuzz input as `NN_tracksMeta.csv`.
#![no_main]

mod common;
mod highd_common;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    highd_common::run(highd_common::Which::TracksMeta, data);
});
