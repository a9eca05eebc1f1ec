//! Integration tests of trajrisk-model (one binary, per the workspace's habit).
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod artefacts;
mod golden;
mod protocol;
mod real_data;
