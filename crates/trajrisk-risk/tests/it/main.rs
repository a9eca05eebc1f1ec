//! Integration tests of the risk engine: geometry against oracles, analytic scenes, the scene
//! schema and properties of the risk maps.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod analytic;
mod decisions;
mod expected;
mod geometry;
mod maps;
mod modes;
mod oracle;
#[path = "../../benches/scene12.rs"]
mod scene12;
mod scene_json;
mod ttc_oracle;

/// The reading of eq. 17 for a pair that never touches: the literal one (`TTC = t_f`) or
/// ours (no temporal term); the tests that cover both loop over `literal`.
fn no_contact_reading(literal: bool) -> trajrisk_risk::NoContactTtc {
    if literal {
        trajrisk_risk::NoContactTtc::Horizon
    } else {
        trajrisk_risk::NoContactTtc::None
    }
}
