//! Prints, per scene file, the union's members, every fifth a_x row of each lateral behaviour
//! (peak risk, its rise over the best contact-free candidate, first contact, admissibility) and
//! the decision: what a reader needs to work a decision fixture's expected answer out by hand.
//!
//! `cargo run -p trajrisk-risk --example decision_table [-- SCENE.json...]`
//! (default: the decision fixtures of `testdata/scenes/`).

use std::path::PathBuf;

use trajrisk_core::scene::Scene;
use trajrisk_risk::{Assessment, RiskConfig, assess};

const FIXTURES: [&str; 8] = [
    "decision_following.json",
    "decision_slower_leader.json",
    "decision_fast_car_behind.json",
    "decision_no_way_out.json",
    "decision_cut_in.json",
    "decision_overlap.json",
    "car_following.json",
    "cut_in.json",
];

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut paths: Vec<PathBuf> = std::env::args().skip(1).map(PathBuf::from).collect();
    if paths.is_empty() {
        let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../testdata/scenes");
        paths = FIXTURES.iter().map(|name| dir.join(name)).collect();
    }
    for path in &paths {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("reading {}: {e}", path.display()))?;
        let scene: Scene =
            serde_json::from_str(&text).map_err(|e| format!("parsing {}: {e}", path.display()))?;
        scene.validate()?;
        let r = assess(&scene, &RiskConfig::default())?;
        print_table(&path.display().to_string(), &r);
    }
    Ok(())
}

fn print_table(name: &str, r: &Assessment) {
    println!(
        "== {name}: in {:?} out {:?} best {:?}",
        r.in_union, r.out_of_reach, r.criterion_reference
    );
    for c in r
        .candidates
        .iter()
        .filter(|c| ((c.accel_mps2 * 10.0).round() as i64) % 5 == 0)
    {
        println!(
            "{:5} {:+.1} max {:.4} rise {:.4} contact {:?} adm {}",
            c.lateral.as_str(),
            c.accel_mps2,
            c.max_risk,
            c.risk_rise,
            c.first_contact_s,
            c.admissible
        );
    }
    let rec = r.recommended();
    println!(
        "rec {} {:+.1} {:?} optional {:?}",
        rec.lateral.as_str(),
        rec.accel_mps2,
        r.recommendation,
        r.optional
    );
}
