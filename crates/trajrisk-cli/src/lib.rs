//! The library half of the `trajrisk` binary: the scene pipeline that joins data, model and
//! risk (the one place all three meet), so that benchmarks and tests can call it.

pub mod pipeline;
