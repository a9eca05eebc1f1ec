//! `trajrisk replay` on one real US-101 scenario: what the summary must add up to, its
//! independence from the thread count, and the error on input without a complete window.

use std::process::Command;

use crate::{json_of, testdata, trajrisk};

fn replay_json(threads: &str) -> serde_json::Value {
    replay_with(threads, &[])
}

fn replay_with(threads: &str, more: &[&str]) -> serde_json::Value {
    let input = testdata("real-us101/USA_US101-4_1_T-1.xml.gz");
    let out = Command::new(env!("CARGO_BIN_EXE_trajrisk"))
        .env("RAYON_NUM_THREADS", threads)
        .args([
            "replay",
            "--format",
            "commonroad",
            "--samples",
            "4",
            "--json",
        ])
        .args(more)
        .arg("--input")
        .arg(&input)
        .output()
        .unwrap();
    json_of(&out)
}

#[test]
fn the_candidate_rows_are_what_the_summary_and_the_recommendations_are_made_of() {
    let v = replay_with("2", &["--candidates"]);
    let scenes = v["scenes"].as_array().unwrap();
    let mut pairs = Vec::new();
    for row in scenes {
        let candidates = row["candidates"].as_array().unwrap();
        assert!(candidates.len() >= 101, "{}", candidates.len());
        // The recommendation is one of the rows, with the same probability and the same
        // contacts with the recorded futures.
        let d = &row["predicted"];
        let rec: Vec<&serde_json::Value> = candidates
            .iter()
            .filter(|c| c["lateral"] == d["lateral"] && c["accel_mps2"] == d["accel_mps2"])
            .collect();
        assert_eq!(rec.len(), 1, "{row}");
        assert_eq!(rec[0]["collision_probability"], d["collision_probability"]);
        assert_eq!(
            rec[0]["touches_ahead"].as_bool(),
            Some(!d["touches_ahead"].is_null())
        );
        assert_eq!(
            rec[0]["touches_behind"].as_bool(),
            Some(!d["touches_behind"].is_null())
        );
        // An admissible recommendation is a row marked admissible; P(contact ahead) is a
        // part of P(contact).
        assert!(!d["admissible"].as_bool().unwrap() || rec[0]["admissible"].as_bool().unwrap());
        for c in candidates {
            let (p, pa) = (
                c["collision_probability"].as_f64().unwrap(),
                c["collision_probability_ahead"].as_f64().unwrap(),
            );
            assert!((0.0..=p + 1e-12).contains(&pa), "{c}");
            let touches =
                c["touches_ahead"].as_bool().unwrap() || c["touches_behind"].as_bool().unwrap();
            pairs.push((p, touches));
        }
    }
    // The reliability bins are the rows binned.
    let bins = v["summary"]["reliability"].as_array().unwrap();
    let mut lo = 0.0;
    for (b, bin) in bins.iter().enumerate() {
        let hi = bin["p_max"].as_f64().unwrap();
        let inside: Vec<&(f64, bool)> = pairs
            .iter()
            .filter(|(p, _)| (b == 0 || *p > lo + 1e-12) && *p <= hi + 1e-12)
            .collect();
        assert_eq!(bin["candidates"].as_u64().unwrap() as usize, inside.len());
        let touching = inside.iter().filter(|(_, t)| *t).count();
        assert_eq!(bin["touching"].as_u64().unwrap() as usize, touching);
        lo = hi;
    }
    // Listing the candidates changes nothing else.
    let plain = replay_json("2");
    assert_eq!(v["summary"], plain["summary"]);
    assert!(plain["scenes"][0].get("candidates").is_none());
}

#[test]
fn the_summary_adds_up_and_does_not_depend_on_the_thread_count() {
    let v = replay_json("2");
    let s = &v["summary"];
    let scenes = v["scenes"].as_array().unwrap();
    assert_eq!(s["scenes"].as_u64().unwrap() as usize, scenes.len());
    assert!(scenes.len() >= 3, "{}", scenes.len());
    // Every scene is an ego with 3 s of history and 5 s of future at t0.
    for row in scenes {
        assert_eq!(row["frame"].as_i64().unwrap() % 30, 0, "{row}");
    }
    // Each row touches counted once per engine, and the fractions are the counts over scenes.
    for engine in ["predicted", "constant_velocity"] {
        let ahead = scenes
            .iter()
            .filter(|r| !r[engine]["touches_ahead"].is_null())
            .count();
        assert_eq!(s[engine]["touches_ahead"].as_u64().unwrap() as usize, ahead);
        let fraction = s[engine]["ahead_fraction"].as_f64().unwrap();
        assert!((fraction - ahead as f64 / scenes.len() as f64).abs() < 1e-12);
    }
    // The reliability bins partition every candidate of every scene (3 lateral behaviours at
    // most, 101 a_x each), and an observed fraction is touching / candidates.
    let bins = s["reliability"].as_array().unwrap();
    let total: u64 = bins.iter().map(|b| b["candidates"].as_u64().unwrap()).sum();
    assert!(total as usize >= scenes.len() * 101 && total as usize <= scenes.len() * 303);
    for b in bins {
        let (n, t) = (
            b["candidates"].as_u64().unwrap(),
            b["touching"].as_u64().unwrap(),
        );
        assert!(t <= n);
        if n > 0 {
            assert!((b["observed"].as_f64().unwrap() - t as f64 / n as f64).abs() < 1e-12);
            let mean = b["mean_predicted"].as_f64().unwrap();
            assert!(
                mean >= b["p_min"].as_f64().unwrap() - 1e-9
                    && mean <= b["p_max"].as_f64().unwrap() + 1e-9
            );
        }
    }
    // The decisions do not depend on the thread count; the probabilities only to the rounding
    // of the network's f32 outputs, whose batches are cut by thread (a mode's probability
    // enters P(contact) directly).
    assert_close(&v, &replay_json("1"), "replay");
}

/// `a` and `b` equal but for numbers within 1e-6 of each other.
fn assert_close(a: &serde_json::Value, b: &serde_json::Value, at: &str) {
    use serde_json::Value;
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            assert!((x - y).abs() <= 1e-6, "{at}: {x} vs {y}");
        }
        (Value::Array(x), Value::Array(y)) => {
            assert_eq!(x.len(), y.len(), "{at}");
            for (i, (x, y)) in x.iter().zip(y).enumerate() {
                assert_close(x, y, &format!("{at}[{i}]"));
            }
        }
        (Value::Object(x), Value::Object(y)) => {
            assert_eq!(
                x.keys().collect::<Vec<_>>(),
                y.keys().collect::<Vec<_>>(),
                "{at}"
            );
            for (k, x) in x {
                assert_close(x, &y[k], &format!("{at}.{k}"));
            }
        }
        _ => assert_eq!(a, b, "{at}"),
    }
}

#[test]
fn input_without_a_complete_window_is_an_error() {
    // The hand-made scenario lasts less than the 8 s a window needs.
    let input = testdata("commonroad/straight_2018a.xml");
    let out = trajrisk(&[
        "replay",
        "--format",
        "commonroad",
        "--input",
        input.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no scene to replay"), "{err}");
}
