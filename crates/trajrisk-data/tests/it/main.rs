//! Integration tests of the data pipeline: readers on tiny fixtures, bad input, the cache.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod full_dataset;
