//! `trajrisk screen`: the gap, headways and leader against a computation from the raw highD
//! rows written here (and against the fixture's own highD `dhw`, `thw`, `ttc`,
//! `precedingId` columns), the Parquet file read back with the `parquet` crate, and the
//! errors that must leave no file.

use std::collections::{BTreeSet, HashMap};
use std::io::Read;
use std::path::Path;

use arrow_array::{Array, Float64Array, Int16Array, Int64Array, RecordBatch, StringArray};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;

use crate::{s, testdata, trajrisk};

/// One raw row of a highD tracks file, as the file has it (upper-left corner, image axes).
#[derive(Debug, Clone, Copy)]
struct Raw {
    x: f64,
    width: f64,
    x_velocity: f64,
    dhw: f64,
    thw: f64,
    ttc: f64,
    preceding_id: i64,
    lane_id: i64,
}

fn read_text(path: &Path) -> String {
    let bytes = std::fs::read(path).unwrap();
    if path.extension().is_some_and(|e| e == "gz") {
        let mut out = String::new();
        flate2::read::GzDecoder::new(&bytes[..])
            .read_to_string(&mut out)
            .unwrap();
        out
    } else {
        String::from_utf8(bytes).unwrap()
    }
}

/// `(frame, id) -> row` and `id -> drivingDirection` of a highD recording.
fn raw_recording(dir: &Path, tracks: &str) -> (HashMap<(i64, i64), Raw>, HashMap<i64, i64>) {
    let table = |text: &str| -> (Vec<String>, Vec<Vec<String>>) {
        let mut lines = text.lines();
        let header = lines
            .next()
            .unwrap()
            .split(',')
            .map(str::to_owned)
            .collect();
        let rows = lines
            .filter(|l| !l.is_empty())
            .map(|l| l.split(',').map(str::to_owned).collect())
            .collect();
        (header, rows)
    };
    let col = |h: &[String], name: &str| h.iter().position(|c| c == name).unwrap();
    let (h, rows) = table(&read_text(&dir.join("01_tracksMeta.csv")));
    let (id, dir_col) = (col(&h, "id"), col(&h, "drivingDirection"));
    let direction = rows
        .iter()
        .map(|r| (r[id].parse().unwrap(), r[dir_col].parse().unwrap()))
        .collect();
    let (h, rows) = table(&read_text(&dir.join(tracks)));
    let c: Vec<usize> = [
        "frame",
        "id",
        "x",
        "width",
        "xVelocity",
        "dhw",
        "thw",
        "ttc",
        "precedingId",
        "laneId",
    ]
    .iter()
    .map(|n| col(&h, n))
    .collect();
    let f = |r: &[String], k: usize| -> f64 { r[c[k]].parse().unwrap() };
    let raw = rows
        .iter()
        .map(|r| {
            (
                (f(r, 0) as i64, f(r, 1) as i64),
                Raw {
                    x: f(r, 2),
                    width: f(r, 3),
                    x_velocity: f(r, 4),
                    dhw: f(r, 5),
                    thw: f(r, 6),
                    ttc: f(r, 7),
                    preceding_id: f(r, 8) as i64,
                    lane_id: f(r, 9) as i64,
                },
            )
        })
        .collect();
    (raw, direction)
}

/// Leader and gap from the raw rows: the nearest vehicle ahead in the driving direction with
/// the same `laneId`, bumper to bumper. Direction 2 drives towards +x: the own front is at
/// `x + width`, the leader's rear at its `x`; direction 1 towards -x: the own front is at `x`,
/// the leader's rear at `x + width`.
fn raw_leader(
    raw: &HashMap<(i64, i64), Raw>,
    direction: &HashMap<i64, i64>,
    at: &[(i64, i64)],
    frame: i64,
    id: i64,
) -> Option<(i64, f64)> {
    let own = raw[&(frame, id)];
    let sign = if direction[&id] == 2 { 1.0 } else { -1.0 };
    let centre = |r: &Raw| sign * (r.x + 0.5 * r.width);
    at.iter()
        .filter(|&&(f, j)| f == frame && j != id && direction[&j] == direction[&id])
        .map(|&(_, j)| (j, raw[&(frame, j)]))
        .filter(|(_, r)| r.lane_id == own.lane_id && centre(r) > centre(&own))
        .min_by(|a, b| centre(&a.1).total_cmp(&centre(&b.1)).then(a.0.cmp(&b.0)))
        .map(|(j, r)| {
            let gap = if sign > 0.0 {
                r.x - (own.x + own.width)
            } else {
                own.x - (r.x + r.width)
            };
            (j, gap)
        })
}

/// The table as read back: its batches.
fn read_parquet(path: &Path) -> (Vec<RecordBatch>, HashMap<String, String>) {
    let file = std::fs::File::open(path).unwrap();
    let builder = ParquetRecordBatchReaderBuilder::try_new(file).unwrap();
    let kv = builder
        .metadata()
        .file_metadata()
        .key_value_metadata()
        .map(|kv| {
            kv.iter()
                .map(|e| (e.key.clone(), e.value.clone().unwrap_or_default()))
                .collect()
        })
        .unwrap_or_default();
    let batches = builder.build().unwrap().map(|b| b.unwrap()).collect();
    (batches, kv)
}

fn column<'a, T: 'static>(b: &'a RecordBatch, name: &str) -> &'a T {
    b.column_by_name(name)
        .unwrap_or_else(|| panic!("no column {name}"))
        .as_any()
        .downcast_ref::<T>()
        .unwrap_or_else(|| panic!("column {name} has another type"))
}

fn opt_f64(a: &Float64Array, i: usize) -> Option<f64> {
    (!a.is_null(i)).then(|| a.value(i))
}

fn opt_i64(a: &Int64Array, i: usize) -> Option<i64> {
    (!a.is_null(i)).then(|| a.value(i))
}

#[test]
fn gap_headways_and_leader_match_the_raw_rows_and_the_fixtures_highd_columns() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("screen.parquet");
    let sample = testdata("highd-sample");
    let o = trajrisk(&[
        "screen",
        "--format",
        "highd",
        "--input",
        s(&sample),
        "--out",
        s(&out),
        "--no-predict",
        "--every-s",
        "2",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (raw, direction) = raw_recording(&sample, "01_tracks.csv.gz");
    // Every 2 s at 25 Hz from frame 1: frames 1, 51, 101, ...
    let keys: BTreeSet<(i64, i64)> = raw
        .keys()
        .copied()
        .filter(|(f, _)| (f - 1) % 50 == 0)
        .collect();
    let at: Vec<(i64, i64)> = keys.iter().copied().collect();
    let (batches, _) = read_parquet(&out);
    let mut seen = BTreeSet::new();
    let (mut rows, mut with_leader, mut with_column) = (0, 0, 0);
    for b in &batches {
        let (frame, id) = (
            column::<Int64Array>(b, "frame"),
            column::<Int64Array>(b, "vehicle_id"),
        );
        let leader = column::<Int64Array>(b, "leader_id");
        let (dhw, thw, ttc) = (
            column::<Float64Array>(b, "dhw_m"),
            column::<Float64Array>(b, "thw_s"),
            column::<Float64Array>(b, "ttc_1d_s"),
        );
        let vx = column::<Float64Array>(b, "vx_mps");
        for i in 0..b.num_rows() {
            rows += 1;
            let (f, v) = (frame.value(i), id.value(i));
            assert!(seen.insert((f, v)), "row ({f}, {v}) twice");
            let own = raw[&(f, v)];
            // The road-frame speed is the file's |xVelocity| (every vehicle drives forward).
            assert!((vx.value(i) - own.x_velocity.abs()).abs() < 1e-9);
            let expected = raw_leader(&raw, &direction, &at_frame(&at, f), f, v);
            assert_eq!(
                opt_i64(leader, i),
                expected.map(|e| e.0),
                "leader of {v} at frame {f}"
            );
            let Some((lead, gap)) = expected else {
                assert!(dhw.is_null(i) && thw.is_null(i) && ttc.is_null(i));
                continue;
            };
            with_leader += 1;
            // Positions and widths are given to 0.01 m; the reader's box centres are exact
            // sums of them, so the gaps agree to rounding.
            assert!(
                (dhw.value(i) - gap).abs() < 1e-6,
                "dhw {} vs {gap}",
                dhw.value(i)
            );
            let speed = own.x_velocity.abs();
            assert!((opt_f64(thw, i).unwrap() - gap / speed).abs() < 1e-6);
            let closing = speed - raw[&(f, lead)].x_velocity.abs();
            match opt_f64(ttc, i) {
                Some(t) => {
                    assert!(closing > 0.0 && (t - gap / closing).abs() < 1e-6 * (1.0 + t.abs()))
                }
                None => assert!(closing <= 0.0),
            }
            // The fixture's own columns (computed by the simulator from unrounded positions
            // and speeds, written to 0.01) where it names the same leader.
            if own.preceding_id == lead {
                with_column += 1;
                assert!(
                    (dhw.value(i) - own.dhw).abs() <= 0.03,
                    "dhw {} vs file {}",
                    dhw.value(i),
                    own.dhw
                );
                assert!(
                    (thw.value(i) - own.thw).abs() <= 0.011,
                    "thw {} vs file {}",
                    thw.value(i),
                    own.thw
                );
                if let Some(t) = opt_f64(ttc, i).filter(|t| *t < 100.0) {
                    // TTC = gap / closing: the 0.01 m/s rounding of two speeds is a relative
                    // error of 0.02 / closing.
                    let tolerance = 0.011 + t * 0.021 / closing + 0.03 / closing;
                    assert!(
                        (t - own.ttc).abs() <= tolerance,
                        "ttc {t} vs file {}",
                        own.ttc
                    );
                }
            }
        }
    }
    assert_eq!(
        rows,
        keys.len(),
        "one row per vehicle present at each screened frame"
    );
    assert_eq!(seen, keys);
    assert!(with_leader > rows / 2, "{with_leader} of {rows}");
    assert!(
        with_column > with_leader * 9 / 10,
        "{with_column} of {with_leader}"
    );
}

fn at_frame(at: &[(i64, i64)], frame: i64) -> Vec<(i64, i64)> {
    at.iter().copied().filter(|&(f, _)| f == frame).collect()
}

#[test]
fn the_table_reads_back_with_its_schema_units_and_nulls() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("screen.parquet");
    let tiny = testdata("highd-tiny");
    let o = trajrisk(&[
        "screen",
        "--format",
        "highd",
        "--input",
        s(&tiny),
        "--out",
        s(&out),
        "--every-s",
        "0",
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let (batches, kv) = read_parquet(&out);
    let schema = batches[0].schema();
    let names: Vec<&str> = schema.fields().iter().map(|f| f.name().as_str()).collect();
    assert_eq!(
        names,
        [
            "recording",
            "vehicle_id",
            "frame",
            "t_s",
            "lane",
            "x_m",
            "y_m",
            "vx_mps",
            "vy_mps",
            "ax_mps2",
            "leader_id",
            "dhw_m",
            "thw_s",
            "ttc_1d_s",
            "drac_mps2",
            "ttc_s",
            "ttc_other_id",
            "min_distance_m",
            "risk_max",
            "p_contact",
            "risk_best",
            "recommended_lateral",
            "recommended_accel_mps2",
            "not_assessed"
        ]
    );
    for f in schema.fields() {
        let m = f.metadata();
        assert!(m.contains_key("unit"), "{} has no unit", f.name());
        assert!(
            m.get("definition").is_some_and(|d| !d.is_empty()),
            "{}",
            f.name()
        );
        if f.name().ends_with("_s") {
            assert_eq!(m["unit"], "s", "{}", f.name());
        }
    }
    assert!(kv.contains_key("trajrisk.screen.columns"));
    let run: serde_json::Value = serde_json::from_str(&kv["trajrisk.screen.run"]).unwrap();
    assert_eq!(run["format"], "highd");
    assert_eq!(run["summary"], summary["summary"]);
    // highd-tiny: three vehicles over frames 1-26, every frame screened: 78 rows. Vehicles 1
    // and 2 drive side by side at 20 m/s in the two lanes next to the median (box centres at
    // image y 22 and 26, markings at 20, 24, 28; the file's laneId says 5 for both, the lane
    // comes from the centre), 16 m apart along x and 2 m across: no leader, boxes never
    // touching, sqrt(16² + 2²) m apart. Vehicle 3 is alone in the other direction.
    let rows: usize = batches.iter().map(RecordBatch::num_rows).sum();
    assert_eq!(rows, 78);
    assert_eq!(summary["summary"]["rows"], 78);
    let b = &batches[0];
    let id = column::<Int64Array>(b, "vehicle_id");
    let leader = column::<Int64Array>(b, "leader_id");
    let dhw = column::<Float64Array>(b, "dhw_m");
    let thw = column::<Float64Array>(b, "thw_s");
    let ttc2 = column::<Float64Array>(b, "ttc_s");
    let dmin = column::<Float64Array>(b, "min_distance_m");
    let lane = column::<Int16Array>(b, "lane");
    let lateral = column::<StringArray>(b, "recommended_lateral");
    let not_assessed = column::<StringArray>(b, "not_assessed");
    let risk = column::<Float64Array>(b, "risk_max");
    let p = column::<Float64Array>(b, "p_contact");
    for i in 0..b.num_rows() {
        assert!(leader.is_null(i) && dhw.is_null(i) && thw.is_null(i));
        match id.value(i) {
            v @ (1 | 2) => {
                assert_eq!(lane.value(i), if v == 1 { 0 } else { 1 });
                assert!(ttc2.is_null(i));
                assert!(
                    (dmin.value(i) - 16f64.hypot(2.0)).abs() < 1e-9,
                    "{}",
                    dmin.value(i)
                );
            }
            _ => {
                // Alone on its carriageway.
                assert!(leader.is_null(i) && ttc2.is_null(i) && dmin.is_null(i));
                assert_eq!(lane.value(i), 0);
            }
        }
        // Nobody has a full history here: every ego is assessed with constant-velocity
        // others, and the mean mode's probability of contact is 0 or 1.
        assert!(not_assessed.is_null(i));
        assert!(!lateral.is_null(i));
        assert!((0.0..=1.0).contains(&risk.value(i)));
        assert!(p.value(i) == 0.0 || p.value(i) == 1.0);
    }
    assert_eq!(summary["summary"]["model_predictions"], 0);
    assert_eq!(summary["summary"]["assessed"], 78);
    // Nothing but the table in the directory: the temporary file is gone.
    let entries: Vec<_> = std::fs::read_dir(d.path()).unwrap().collect();
    assert_eq!(entries.len(), 1);
}

#[test]
fn predicted_rows_carry_the_predictive_columns() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("screen.parquet");
    let sample = testdata("highd-sample");
    // Frames 1, 2501, 5001 (100 s apart): about 60 scenes, each predicted and assessed.
    let o = trajrisk(&[
        "screen",
        "--format",
        "highd",
        "--input",
        s(&sample),
        "--out",
        s(&out),
        "--every-s",
        "100",
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let (batches, _) = read_parquet(&out);
    let mut assessed = 0;
    for b in &batches {
        let risk = column::<Float64Array>(b, "risk_max");
        let best = column::<Float64Array>(b, "risk_best");
        let p = column::<Float64Array>(b, "p_contact");
        let accel = column::<Float64Array>(b, "recommended_accel_mps2");
        let lateral = column::<StringArray>(b, "recommended_lateral");
        for i in 0..b.num_rows() {
            assert!(!risk.is_null(i), "every vehicle-instant is assessed here");
            assessed += 1;
            assert!((0.0..=1.0).contains(&risk.value(i)));
            // The lowest peak over the candidates is at most that of any one of them.
            assert!(best.value(i) <= risk.value(i) + 1e-12);
            assert!(p.value(i) == 0.0 || p.value(i) == 1.0);
            assert!((-5.0..=5.0).contains(&accel.value(i)));
            assert!(["keep", "left", "right"].contains(&lateral.value(i)));
        }
    }
    assert_eq!(summary["summary"]["assessed"], assessed);
    assert!(summary["summary"]["model_predictions"].as_u64().unwrap() > 20);
    for w in summary["worst"].as_array().unwrap() {
        let cmd = w["assess"]["command"].as_str().unwrap();
        assert!(
            cmd.starts_with("trajrisk assess --format highd --input "),
            "{cmd}"
        );
        assert!(cmd.ends_with(&format!("--frame {}", w["frame"])), "{cmd}");
    }
}

/// A highD recording directory holding `tracks` as its tracks file.
fn recording_with_tracks(dir: &Path, tracks: &[u8]) {
    let tiny = testdata("highd-tiny");
    for f in ["01_recordingMeta.csv", "01_tracksMeta.csv"] {
        std::fs::copy(tiny.join(f), dir.join(f)).unwrap();
    }
    std::fs::write(dir.join("01_tracks.csv"), tracks).unwrap();
}

#[test]
fn empty_or_corrupt_input_is_an_error_and_writes_no_file() {
    let header = read_text(&testdata("highd-tiny/01_tracks.csv"))
        .lines()
        .next()
        .unwrap()
        .to_owned();
    let cases: [(&str, Vec<u8>); 3] = [
        ("empty", Vec::new()),
        ("header only", format!("{header}\n").into_bytes()),
        (
            "corrupt",
            (0..4000u32).map(|i| (i * 7919 % 251) as u8).collect(),
        ),
    ];
    for (what, bytes) in cases {
        let d = tempfile::tempdir().unwrap();
        let input = d.path().join("in");
        std::fs::create_dir(&input).unwrap();
        recording_with_tracks(&input, &bytes);
        let out = d.path().join("out").join("screen.parquet");
        std::fs::create_dir(out.parent().unwrap()).unwrap();
        let o = trajrisk(&[
            "screen",
            "--format",
            "highd",
            "--input",
            s(&input),
            "--out",
            s(&out),
            "--no-predict",
        ]);
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{what}: accepted");
        assert!(!stderr.contains("panicked"), "{what}: {stderr}");
        assert!(
            stderr.contains("01_tracks.csv") || stderr.contains("no vehicle"),
            "{what}: the message names the file or says what is missing: {stderr}"
        );
        let left: Vec<_> = std::fs::read_dir(out.parent().unwrap()).unwrap().collect();
        assert!(left.is_empty(), "{what}: {left:?} left behind");
    }
}

#[test]
fn a_failed_screening_keeps_the_previous_table() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("screen.parquet");
    std::fs::write(&out, b"previous").unwrap();
    let o = trajrisk(&[
        "screen",
        "--format",
        "highd",
        "--input",
        s(&d.path().join("missing")),
        "--out",
        s(&out),
    ]);
    assert!(!o.status.success());
    assert_eq!(std::fs::read(&out).unwrap(), b"previous");
}

/// SIGKILLed at moments spread over a whole run, `screen` leaves either no table or a
/// complete one under the name, never a part of one.
#[cfg(unix)]
#[test]
fn a_killed_screening_never_leaves_half_a_table() {
    use std::time::Instant;

    let d = tempfile::tempdir().unwrap();
    let sample = testdata("highd-sample");
    let args = |out: &Path| -> Vec<String> {
        [
            "screen",
            "--format",
            "highd",
            "--input",
            s(&sample),
            "--out",
            s(out),
            "--no-predict",
        ]
        .iter()
        .map(|a| a.to_string())
        .collect()
    };
    let reference = d.path().join("reference.parquet");
    let start = Instant::now();
    let o = trajrisk(
        &args(&reference)
            .iter()
            .map(String::as_str)
            .collect::<Vec<_>>(),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let full = start.elapsed();
    let rows = |p: &Path| -> usize { read_parquet(p).0.iter().map(RecordBatch::num_rows).sum() };
    let expected = rows(&reference);
    for k in 0..6u32 {
        let dir = d.path().join(format!("run{k}"));
        std::fs::create_dir(&dir).unwrap();
        let out = dir.join("screen.parquet");
        let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_trajrisk"))
            .args(args(&out))
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        // From early in the read to the very end of the write.
        std::thread::sleep(full.mul_f64(0.3 + 0.15 * f64::from(k)));
        let _ = child.kill();
        let _ = child.wait();
        if out.exists() {
            assert_eq!(
                rows(&out),
                expected,
                "kill {k}: a table, but not the whole one"
            );
        }
        // Nothing else under a name that is not hidden.
        for e in std::fs::read_dir(&dir).unwrap() {
            let name = e.unwrap().file_name().to_string_lossy().into_owned();
            assert!(
                name == "screen.parquet" || name.starts_with(".screen.parquet."),
                "{name}"
            );
        }
    }
}
