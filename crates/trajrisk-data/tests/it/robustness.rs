//! The stable counterpart of the fuzzers in `fuzz/` (seconds, in CI): seeded mutations of every
//! fixture (byte flips, truncation at every line and at field borders, deleted and duplicated
//! lines, huge and non-finite numbers, wrong encodings) must each give a valid result or an
//! error naming the file (and, for a parse error, the line), never a panic.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;

use trajrisk_data::DataError;
use trajrisk_data::cache::{MANIFEST_FILE, SAMPLES_FILE, SampleCache};
use trajrisk_data::highd::read_recording;
use trajrisk_data::ngsim::read_file;

use crate::{HIGHD_FILES, highd_files, testdata};

/// A small deterministic generator (xorshift64*), so every run mutates the same way.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// The mutants of one text file.
fn mutants(original: &[u8], seed: u64) -> Vec<(String, Vec<u8>)> {
    let mut rng = Rng(seed);
    let mut out = Vec::new();
    let lines: Vec<&[u8]> = original.split(|&b| b == b'\n').collect();
    // Truncation at every line border and at the field borders of the first lines.
    let mut cuts: Vec<usize> = original
        .iter()
        .enumerate()
        .filter(|&(k, &b)| b == b'\n' || (b == b',' && k < 600))
        .map(|(k, _)| k)
        .collect();
    cuts.push(0);
    for c in cuts {
        out.push((format!("cut at {c}"), original[..c].to_vec()));
        out.push((
            format!("cut after {c}"),
            original[..=c.min(original.len() - 1)].to_vec(),
        ));
    }
    for _ in 0..60 {
        let mut m = original.to_vec();
        let k = rng.below(m.len());
        m[k] = (rng.next() & 0xff) as u8;
        out.push((format!("byte {k} flipped"), m));
    }
    for k in 0..lines.len() {
        let deleted: Vec<&[u8]> = lines
            .iter()
            .enumerate()
            .filter(|&(i, _)| i != k)
            .map(|(_, l)| *l)
            .collect();
        out.push((format!("line {} deleted", k + 1), deleted.join(&b'\n')));
        let mut dup = lines.clone();
        dup.insert(k, lines[k]);
        out.push((format!("line {} duplicated", k + 1), dup.join(&b'\n')));
    }
    for value in [
        "1e308",
        "-1e308",
        "1e999",
        "99999999999999999999999",
        "NaN",
        "inf",
        "-0",
        "",
    ] {
        for _ in 0..6 {
            let k = 1 + rng.below(lines.len() - 1);
            let fields: Vec<&[u8]> = lines[k].split(|&b| b == b',' || b == b' ').collect();
            let f = rng.below(fields.len());
            let mut new_fields: Vec<Vec<u8>> = fields.iter().map(|f| f.to_vec()).collect();
            new_fields[f] = value.as_bytes().to_vec();
            let sep = if lines[k].contains(&b',') { b',' } else { b' ' };
            let mut ls: Vec<Vec<u8>> = lines.iter().map(|l| l.to_vec()).collect();
            ls[k] = new_fields.join(&sep);
            out.push((
                format!("line {} field {f} = {value}", k + 1),
                ls.join(&b'\n'),
            ));
        }
    }
    // Wrong encodings: UTF-16 (with its BOM), Latin-1 bytes, a UTF-8 BOM, CR LF line ends.
    let text = String::from_utf8_lossy(original);
    let mut utf16 = vec![0xff, 0xfe];
    utf16.extend(text.encode_utf16().flat_map(u16::to_le_bytes));
    out.push(("utf-16".to_owned(), utf16));
    let mut latin1 = original.to_vec();
    let k = original.len() / 2;
    latin1.splice(k..k, [0xe9, 0xfc]);
    out.push(("latin-1 bytes".to_owned(), latin1));
    let mut bom = vec![0xef, 0xbb, 0xbf];
    bom.extend_from_slice(original);
    out.push(("utf-8 bom".to_owned(), bom));
    out.push(("crlf".to_owned(), text.replace('\n', "\r\n").into_bytes()));
    out
}

/// Runs `read` on every mutant; it must not panic, and an error must name `file`.
fn check_all(
    what: &str,
    mutants: Vec<(String, Vec<u8>)>,
    read: impl Fn(&[u8]) -> Result<(), DataError>,
    file: &str,
) {
    let mut errors = 0;
    for (name, bytes) in &mutants {
        let result = catch_unwind(AssertUnwindSafe(|| read(bytes)));
        match result {
            Err(_) => panic!("{what}: {name}: the reader panicked"),
            Ok(Ok(())) => {}
            Ok(Err(e)) => {
                errors += 1;
                let text = e.to_string();
                assert!(
                    text.contains(file),
                    "{what}: {name}: error does not name {file}: {text}"
                );
                let positioned = matches!(
                    e,
                    DataError::Malformed { .. }
                        | DataError::Truncated { .. }
                        | DataError::NotNumeric { .. }
                        | DataError::NonFinite { .. }
                        | DataError::InvalidValue { .. }
                        | DataError::DuplicateRow { .. }
                        | DataError::FrameBackwards { .. }
                        | DataError::MetaMismatch { .. }
                );
                if positioned {
                    assert!(text.contains("line "), "{what}: {name}: no line in: {text}");
                }
            }
        }
    }
    assert!(
        errors > 0,
        "{what}: no mutant was refused; the test proves nothing"
    );
}

fn highd_with(which: usize, bytes: &[u8], dir: &Path) -> Result<(), DataError> {
    let tiny = testdata("highd-tiny");
    for (k, name) in HIGHD_FILES.iter().enumerate() {
        let content = if k == which {
            bytes.to_vec()
        } else {
            std::fs::read(tiny.join(name)).unwrap()
        };
        std::fs::write(dir.join(name), content).unwrap();
    }
    let files = highd_files(dir);
    for smoothing in [None, Some(1.0)] {
        read_recording(
            &files,
            smoothing,
            trajrisk_data::io::DEFAULT_MAX_INPUT_BYTES,
        )?;
    }
    Ok(())
}

#[test]
fn mutated_highd_files_give_results_or_errors_naming_file_and_line() {
    let d = tempfile::tempdir().unwrap();
    for (which, name) in HIGHD_FILES.iter().enumerate() {
        let original = std::fs::read(testdata("highd-tiny").join(name)).unwrap();
        let mutants = mutants(&original, 0x5eed + which as u64);
        // A mutant may make the files disagree: the error then names the other file of the
        // recording (`01_...`), which is right.
        check_all(name, mutants, |b| highd_with(which, b, d.path()), "/01_");
    }
}

#[test]
fn mutated_ngsim_files_give_results_or_errors_naming_file_and_line() {
    let d = tempfile::tempdir().unwrap();
    let raw = std::fs::read(testdata("ngsim-tiny/trajectories-tiny.txt")).unwrap();
    let csv = trajrisk_data::io::read_maybe_gz(
        &testdata("ngsim-tiny/trajectories-tiny-export.csv.gz"),
        trajrisk_data::io::DEFAULT_MAX_INPUT_BYTES,
    )
    .unwrap();
    for (name, original) in [("raw.txt", raw), ("export.csv", csv)] {
        let path = d.path().join(name);
        let read = |b: &[u8]| {
            std::fs::write(&path, b).unwrap();
            read_file(
                &path,
                1,
                Some(1.0),
                trajrisk_data::io::DEFAULT_MAX_INPUT_BYTES,
            )
            .map(|_| ())
        };
        check_all(name, mutants(&original, 0xabc), read, name);
    }
}

#[test]
fn mutated_gzip_files_give_results_or_errors_naming_the_file() {
    let d = tempfile::tempdir().unwrap();
    let gz = std::fs::read(testdata("ngsim-tiny/trajectories-tiny-export.csv.gz")).unwrap();
    let path = d.path().join("export.csv.gz");
    let mut rng = Rng(77);
    let mut all: Vec<(String, Vec<u8>)> = (0..gz.len())
        .map(|c| (format!("cut at {c}"), gz[..c].to_vec()))
        .collect();
    for _ in 0..200 {
        let mut m = gz.clone();
        let k = rng.below(m.len());
        m[k] ^= 1 << rng.below(8);
        all.push((format!("bit flipped in byte {k}"), m));
    }
    let read = |b: &[u8]| {
        std::fs::write(&path, b).unwrap();
        read_file(
            &path,
            1,
            Some(1.0),
            trajrisk_data::io::DEFAULT_MAX_INPUT_BYTES,
        )
        .map(|_| ())
    };
    check_all("gzip", all, read, "export.csv.gz");
}

#[test]
fn mutated_manifests_give_a_cache_or_an_error_naming_the_file() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("cache");
    trajrisk_data::prepare::prepare(
        trajrisk_data::prepare::Format::Highd,
        &[testdata("highd-tiny")],
        &out,
        &crate::short_protocol(),
        &trajrisk_data::prepare::NoProgress,
    )
    .unwrap();
    let manifest = std::fs::read(out.join(MANIFEST_FILE)).unwrap();
    let samples = std::fs::read(out.join(SAMPLES_FILE)).unwrap();
    let read = |m: &[u8]| {
        std::fs::write(out.join(MANIFEST_FILE), m).unwrap();
        SampleCache::open(&out).map(|_| ())
    };
    check_all(MANIFEST_FILE, mutants(&manifest, 3), read, "cache/");
    std::fs::write(out.join(MANIFEST_FILE), &manifest).unwrap();
    let read = |s: &[u8]| {
        std::fs::write(out.join(SAMPLES_FILE), s).unwrap();
        SampleCache::open(&out).map(|_| ())
    };
    let mut rng = Rng(5);
    let mut all: Vec<(String, Vec<u8>)> = [0, 7, 8, 100, samples.len() / 2, samples.len() - 1]
        .iter()
        .map(|&c| (format!("cut at {c}"), samples[..c].to_vec()))
        .collect();
    for _ in 0..50 {
        let mut m = samples.clone();
        let k = rng.below(m.len());
        m[k] ^= 1 << rng.below(8);
        all.push((format!("bit flipped in byte {k}"), m));
    }
    check_all(SAMPLES_FILE, all, read, SAMPLES_FILE);
}

/// Replays the inputs the reader fuzzers found (`testdata/fuzz/<target>/`, none so far for
/// these targets): no panic, and an error names the file.
#[test]
fn fuzz_findings_replay_without_panics() {
    let root = testdata("fuzz");
    let d = tempfile::tempdir().unwrap();
    let targets: [(&str, usize); 3] = [
        ("highd_recording_meta", 0),
        ("highd_tracks_meta", 1),
        ("highd_tracks", 2),
    ];
    for (target, which) in targets {
        let Ok(entries) = std::fs::read_dir(root.join(target)) else {
            continue;
        };
        let inputs = entries.map(|e| {
            let p = e.unwrap().path();
            (p.display().to_string(), std::fs::read(&p).unwrap())
        });
        let file = ["recordingMeta", "tracksMeta", "tracks"][which];
        for (name, bytes) in inputs {
            let r = catch_unwind(AssertUnwindSafe(|| highd_with(which, &bytes, d.path())));
            match r {
                Err(_) => panic!("{name}: panicked"),
                Ok(Err(e)) => assert!(e.to_string().contains(file), "{name}: {e}"),
                Ok(Ok(())) => {}
            }
        }
    }
    // The CommonRoad fuzzer's hang (a lanelet 10^12 m long sampled every metre).
    if let Ok(entries) = std::fs::read_dir(root.join("commonroad")) {
        for e in entries {
            let p = e.unwrap().path();
            let r = catch_unwind(AssertUnwindSafe(|| {
                trajrisk_data::commonroad::read_file(
                    &p,
                    1,
                    Some(1.0),
                    0.2,
                    trajrisk_data::io::DEFAULT_MAX_INPUT_BYTES,
                )
            }));
            match r {
                Err(_) => panic!("{}: panicked", p.display()),
                Ok(Err(e)) => assert!(e.to_string().contains(&*p.to_string_lossy()), "{e}"),
                Ok(Ok(_)) => {}
            }
        }
    }
    for target in ["ngsim_raw", "ngsim_csv", "gzip"] {
        let Ok(entries) = std::fs::read_dir(root.join(target)) else {
            continue;
        };
        for e in entries {
            let p = e.unwrap().path();
            let path = d.path().join("input.txt");
            std::fs::copy(&p, &path).unwrap();
            match catch_unwind(AssertUnwindSafe(|| {
                read_file(
                    &path,
                    1,
                    Some(1.0),
                    trajrisk_data::io::DEFAULT_MAX_INPUT_BYTES,
                )
            })) {
                Err(_) => panic!("{}: panicked", p.display()),
                Ok(Err(e)) => assert!(e.to_string().contains("input.txt"), "{e}"),
                Ok(Ok(_)) => {}
            }
        }
    }
}
