//! Kills and full disks: `prepare` SIGKILLed at random moments never leaves an output that
//! opens as a cache other than a complete one (and on Linux always leaves one), and a full
//! disk ends in a clear error with the previous cache intact.

use std::path::Path;
use std::time::{Duration, Instant};

use trajrisk_data::cache::{MANIFEST_FILE, SAMPLES_FILE, SampleCache};

use crate::{prepare_highd, s, testdata, trajrisk};

fn files_of(dir: &Path) -> (Vec<u8>, Vec<u8>) {
    (
        std::fs::read(dir.join(SAMPLES_FILE)).unwrap(),
        std::fs::read(dir.join(MANIFEST_FILE)).unwrap(),
    )
}

/// 20 kills at moments spread over a whole `prepare` (a few seconds in a debug build, hence
/// ignored): `TRAJRISK_KILLS=20 cargo test -p trajrisk-cli --test it kills -- --ignored`.
#[test]
#[ignore = "about a minute: 20 runs of prepare on the embedded sample"]
fn prepare_killed_at_random_moments_never_leaves_a_cache_that_is_not_complete() {
    let kills: u64 = std::env::var("TRAJRISK_KILLS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(20);
    let d = tempfile::tempdir().unwrap();
    let sample = testdata("highd-sample");
    let old_config = d.path().join("old.toml");
    std::fs::write(&old_config, "[data]\nstride_s = 2.0\n").unwrap();
    // The reference outputs: the previous cache (stride 2 s) and a complete new one (1 s).
    let reference = |out: &Path, config: Option<&Path>| {
        let start = Instant::now();
        prepare_highd(&sample, out, config);
        start.elapsed()
    };
    let out = d.path().join("cache");
    reference(&out, Some(&old_config));
    let old = files_of(&out);
    let full = reference(&d.path().join("complete"), None);
    // The manifest names its output directory, so the complete reference is made in place.
    let new = {
        reference(&out, None);
        files_of(&out)
    };
    let mut seed = 0x9e37_79b9_7f4a_7c15u64;
    let (mut saw_old, mut saw_new) = (0, 0);
    for k in 0..kills {
        // Put the previous cache back, then kill a new prepare after a random delay within
        // 1.2 x the time a whole run takes.
        reference(&out, Some(&old_config));
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        let delay = full.mul_f64((seed % 1000) as f64 / 1000.0 * 1.2);
        let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_trajrisk"))
            .args([
                "prepare",
                "--format",
                "highd",
                "--input",
                s(&sample),
                "--out",
                s(&out),
            ])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(delay);
        let _ = child.kill(); // SIGKILL
        let _ = child.wait();
        match SampleCache::open(&out) {
            Ok(_) => {
                let got = files_of(&out);
                assert!(
                    got == old || got == new,
                    "kill {k} after {delay:?}: a cache that is neither the old nor the new one opened"
                );
                if got == old {
                    saw_old += 1;
                } else {
                    saw_new += 1;
                }
            }
            // Linux exchanges the two directories in one step, so there is always a cache;
            // elsewhere only the instant between the two renames of the fallback has none.
            #[cfg(target_os = "linux")]
            Err(e) => panic!(
                "kill {k} after {delay:?}: no cache at {out:?} ({e}), though the swap is one exchange"
            ),
            #[cfg(not(target_os = "linux"))]
            Err(e) => assert!(
                !out.exists(),
                "kill {k} after {delay:?}: {out:?} exists but does not open: {e}"
            ),
        }
    }
    eprintln!(
        "{kills} kills: the previous cache {saw_old} times, the complete new one {saw_new} times"
    );
}

/// A full disk (a 1 MiB tmpfs, so it needs root; `.ci/run` runs it when it is root): `prepare`
/// fails with a clear error and the previous cache still opens, unchanged.
#[test]
#[ignore = "needs root to mount a 1 MiB tmpfs: cargo test -p trajrisk-cli --test it full_disk -- --ignored"]
fn prepare_on_a_full_disk_fails_clearly_and_keeps_the_previous_cache() {
    let d = tempfile::tempdir().unwrap();
    let mnt = d.path().join("tiny");
    std::fs::create_dir(&mnt).unwrap();
    let mounted = std::process::Command::new("mount")
        .args(["-t", "tmpfs", "-o", "size=1m", "tmpfs", s(&mnt)])
        .stderr(std::process::Stdio::null())
        .status()
        .is_ok_and(|st| st.success());
    // Run on purpose (it is ignored otherwise): a disk that cannot be filled is a failure.
    assert!(
        mounted,
        "cannot mount a tmpfs at {} (not root?)",
        mnt.display()
    );
    struct Unmount<'a>(&'a Path);
    impl Drop for Unmount<'_> {
        fn drop(&mut self) {
            let _ = std::process::Command::new("umount").arg(self.0).status();
        }
    }
    let _guard = Unmount(&mnt);
    let out = mnt.join("cache");
    let config = d.path().join("short.toml");
    std::fs::write(&config, "[data]\nhistory_s = 0.4\nfuture_s = 0.4\nstride_s = 0.2\n[data.split]\nkind = \"legacy\"\n").unwrap();
    prepare_highd(&testdata("highd-tiny"), &out, Some(&config));
    let before = files_of(&out);
    let start = Instant::now();
    let o = trajrisk(&[
        "prepare",
        "--format",
        "highd",
        "--input",
        s(&testdata("highd-sample")),
        "--out",
        s(&out),
    ]);
    assert!(start.elapsed() < Duration::from_secs(120));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "prepare succeeded on a full disk");
    assert!(
        err.contains("No space left on device") && err.contains(s(&mnt)),
        "{err}"
    );
    SampleCache::open(&out).unwrap();
    assert!(files_of(&out) == before, "the previous cache changed");
    // Nothing half-written is left beside it.
    let left: Vec<_> = std::fs::read_dir(&mnt)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(left.len(), 1, "{left:?}");
}
