//! Bad input: every error names the file, the line and the field; nothing panics; a failed
//! `prepare` leaves no cache behind.

use std::path::{Path, PathBuf};

use trajrisk_data::prepare::{Format, NoProgress, prepare};

use crate::{HIGHD_FILES, assert_names, testdata};

/// A copy of the tiny highD fixture in a temporary directory, with `edit` applied to one file.
fn broken_highd(file: &str, edit: impl FnOnce(String) -> String) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec");
    std::fs::create_dir(&rec).unwrap();
    let mut edit = Some(edit);
    for name in HIGHD_FILES {
        let text = std::fs::read_to_string(testdata("highd-tiny").join(name)).unwrap();
        let text = match edit.take_if(|_| name == file) {
            Some(edit) => edit(text),
            None => text,
        };
        std::fs::write(rec.join(name), text).unwrap();
    }
    (dir, rec)
}

fn run(format: Format, input: &Path, dir: &Path) -> String {
    let msg = run_inner(format, input, dir);
    eprintln!("{msg}");
    msg
}

fn run_inner(format: Format, input: &Path, dir: &Path) -> String {
    let out = dir.join("cache");
    let err = prepare(
        format,
        &[input.to_owned()],
        &out,
        &crate::short_protocol(),
        &NoProgress,
    )
    .expect_err("bad input must be an error");
    assert!(!out.exists(), "a failed prepare must not leave a cache");
    let leftovers: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp-"))
        .collect();
    assert!(leftovers.is_empty(), "temporary directory left behind");
    err.to_string()
}

fn replace_line(text: String, line: usize, f: impl FnOnce(&str) -> String) -> String {
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    lines[line - 1] = f(&lines[line - 1]);
    lines.join("\n") + "\n"
}

fn set_field(line: &str, k: usize, value: &str) -> String {
    let mut f: Vec<&str> = line.split(',').collect();
    f[k] = value;
    f.join(",")
}

#[test]
fn non_numeric_field() {
    let (d, rec) = broken_highd("01_tracks.csv", |t| {
        replace_line(t, 5, |l| set_field(l, 2, "abc"))
    });
    let msg = run(Format::Highd, &rec, d.path());
    assert_names(&msg, &["01_tracks.csv", "line 5", "field `x`", "abc"]);
}

#[test]
fn nan_and_infinity() {
    for bad in ["NaN", "inf", "-Infinity"] {
        let (d, rec) = broken_highd("01_tracks.csv", |t| {
            replace_line(t, 7, |l| set_field(l, 6, bad))
        });
        let msg = run(Format::Highd, &rec, d.path());
        assert_names(
            &msg,
            &["01_tracks.csv", "line 7", "field `xVelocity`", "not finite"],
        );
    }
}

#[test]
fn truncated_line() {
    let (d, rec) = broken_highd("01_tracks.csv", |t| {
        replace_line(t, 9, |l| l.split(',').take(5).collect::<Vec<_>>().join(","))
    });
    let msg = run(Format::Highd, &rec, d.path());
    assert_names(&msg, &["01_tracks.csv", "line 9", "truncated"]);
}

#[test]
fn missing_column() {
    let (d, rec) = broken_highd("01_tracks.csv", |t| t.replacen("xVelocity", "xVel", 1));
    let msg = run(Format::Highd, &rec, d.path());
    assert_names(
        &msg,
        &["01_tracks.csv", "line 1", "missing column `xVelocity`"],
    );
}

#[test]
fn frames_going_backwards_and_duplicates() {
    // Lines 2 and 3 are frames 1 and 2 of vehicle 1: swap them.
    let (d, rec) = broken_highd("01_tracks.csv", |t| {
        let mut lines: Vec<&str> = t.lines().collect();
        lines.swap(1, 2);
        lines.join("\n") + "\n"
    });
    let msg = run(Format::Highd, &rec, d.path());
    assert_names(
        &msg,
        &["01_tracks.csv", "line 3", "field `frame`", "goes backwards"],
    );

    let (d, rec) = broken_highd("01_tracks.csv", |t| {
        let mut lines: Vec<&str> = t.lines().collect();
        let dup = lines[4];
        lines.insert(5, dup);
        lines.join("\n") + "\n"
    });
    let msg = run(Format::Highd, &rec, d.path());
    assert_names(
        &msg,
        &[
            "01_tracks.csv",
            "line 6",
            "field `frame`",
            "duplicate row for vehicle 1 at frame 4",
        ],
    );
}

#[test]
fn metadata_that_disagrees_with_the_tracks() {
    let (d, rec) = broken_highd("01_tracksMeta.csv", |t| {
        replace_line(t, 2, |l| set_field(l, 5, "27"))
    });
    let msg = run(Format::Highd, &rec, d.path());
    assert_names(
        &msg,
        &[
            "01_tracksMeta.csv",
            "line 2",
            "field `numFrames`",
            "26 rows",
        ],
    );

    let (d, rec) = broken_highd("01_tracksMeta.csv", |t| {
        replace_line(t, 3, |l| set_field(l, 7, "3"))
    });
    let msg = run(Format::Highd, &rec, d.path());
    assert_names(
        &msg,
        &["01_tracksMeta.csv", "line 3", "field `drivingDirection`"],
    );

    // A vehicle in the tracks that the metadata does not list.
    let (d, rec) = broken_highd("01_tracksMeta.csv", |t| {
        t.lines().take(3).collect::<Vec<_>>().join("\n") + "\n"
    });
    let msg = run(Format::Highd, &rec, d.path());
    assert_names(&msg, &["01_tracks.csv", "field `id`", "vehicle 3"]);
}

#[test]
fn empty_files() {
    let (d, rec) = broken_highd("01_tracks.csv", |t| {
        t.lines().next().unwrap().to_owned() + "\n"
    });
    let msg = run(Format::Highd, &rec, d.path());
    assert_names(&msg, &["01_tracks.csv", "empty"]);
    let (d, rec) = broken_highd("01_tracks.csv", |_| String::new());
    let msg = run(Format::Highd, &rec, d.path());
    assert_names(&msg, &["01_tracks.csv", "empty"]);
}

#[test]
fn missing_files() {
    let (d, rec) = broken_highd("01_tracks.csv", |t| t);
    std::fs::remove_file(rec.join("01_tracksMeta.csv")).unwrap();
    let msg = run(Format::Highd, &rec, d.path());
    assert_names(&msg, &["01_tracksMeta.csv", "not found"]);
    let msg = run(Format::Highd, &d.path().join("nowhere"), d.path());
    assert_names(&msg, &["nowhere", "not found"]);
}

#[test]
fn ngsim_bad_fields() {
    let text = std::fs::read_to_string(testdata("ngsim-tiny/trajectories-tiny.txt")).unwrap();
    let d = tempfile::tempdir().unwrap();
    let cases = [
        (4, 5, "x1", "field `Local_Y`"),
        (6, 13, "nan", "field `Lane_ID`"),
        (8, 13, "0", "field `Lane_ID`"),
    ];
    for (line, k, value, field) in cases {
        let edited = replace_line(text.clone(), line, |l| {
            let mut f: Vec<&str> = l.split_whitespace().collect();
            f[k] = value;
            f.join(" ")
        });
        let path = d.path().join("t.txt");
        std::fs::write(&path, edited).unwrap();
        let msg = run(Format::Ngsim, &path, d.path());
        assert_names(&msg, &["t.txt", &format!("line {line}"), field]);
    }
    let truncated = replace_line(text, 3, |l| {
        l.split_whitespace().take(9).collect::<Vec<_>>().join(" ")
    });
    let path = d.path().join("t.txt");
    std::fs::write(&path, truncated).unwrap();
    let msg = run(Format::Ngsim, &path, d.path());
    assert_names(&msg, &["t.txt", "line 3", "truncated", "9 fields"]);
}

#[test]
fn refuses_to_overwrite_a_directory_that_is_not_a_cache() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("precious");
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("thesis.tex"), "keep me").unwrap();
    let err = prepare(
        Format::Highd,
        &[testdata("highd-tiny")],
        &out,
        &crate::short_protocol(),
        &NoProgress,
    )
    .unwrap_err();
    assert!(
        err.to_string().contains("not a trajrisk sample cache"),
        "{err}"
    );
    assert_eq!(
        std::fs::read_to_string(out.join("thesis.tex")).unwrap(),
        "keep me"
    );
}

/// A gzip bomb: 96 KB of gzip that expands to 96 MiB of plausible NGSIM-like lines is
/// refused once 1 MiB (the configured `max_input_bytes`) has been decompressed, naming the
/// file and the limit, and a plain file over the limit is refused the same way; nothing of
/// either is written.
#[test]
fn input_beyond_max_input_bytes_is_refused_while_reading() {
    use std::io::Write;
    let dir = tempfile::tempdir().unwrap();
    let bomb = dir.path().join("bomb.txt.gz");
    let line = b"1 1 1 1 0.0 0.0 0.0 0.0 15.0 6.0 2 30.0 0.0 1 0 0 0.0 0.0\n";
    let mut enc = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::best());
    let mut written = 0usize;
    while written < 96 << 20 {
        enc.write_all(line).unwrap();
        written += line.len();
    }
    let gz = enc.finish().unwrap();
    assert!(gz.len() < 1 << 20, "{} bytes of gzip", gz.len());
    std::fs::write(&bomb, &gz).unwrap();
    let plain = dir.path().join("plain.txt");
    std::fs::write(&plain, line.repeat((2 << 20) / line.len())).unwrap();
    let mut config = crate::short_protocol();
    config.max_input_bytes = 1 << 20;
    for input in [&bomb, &plain] {
        let out = dir.path().join("cache");
        let err = prepare(
            Format::Ngsim,
            std::slice::from_ref(input),
            &out,
            &config,
            &NoProgress,
        )
        .unwrap_err()
        .to_string();
        assert!(
            err.contains(&input.display().to_string())
                && err.contains("1048576")
                && err.contains("max_input_bytes"),
            "{err}"
        );
        assert!(!out.exists());
    }
    // The default limit reads the plain file (its lines are then judged as data).
    let err = prepare(
        Format::Ngsim,
        std::slice::from_ref(&plain),
        &dir.path().join("cache"),
        &crate::short_protocol(),
        &NoProgress,
    )
    .map(|_| String::new())
    .unwrap_or_else(|e| e.to_string());
    assert!(!err.contains("max_input_bytes"), "{err}");
}
