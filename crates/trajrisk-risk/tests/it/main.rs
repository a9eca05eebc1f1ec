//! Integration tests of the risk engine: geometry against oracles, analytic scenes, the scene
//! schema and properties of the risk maps.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod analytic;
mod decisions;
mod expected;
mod geometry;
mod maps;
mod oracle;
#[path = "../../benches/scene12.rs"]
mod scene12;
mod scene_json;
mod ttc_oracle;
