//! The CLI against hostile outputs: a stdout whose reader goes away after one line, a stdout
//! that cannot be written, and a run SIGKILLed while it writes its results file. Nothing
//! panics, nothing half-written is left at a target, no temporary is left for good.

#![cfg(unix)]
#![allow(clippy::unwrap_used)]

use std::fs::File;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant, SystemTime};

fn gtpfa() -> Command {
    Command::new(assert_cmd::cargo::cargo_bin("gtpfa"))
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Runs `cmd` with stdout piped into a reader that reads one line and closes the pipe; returns
/// that line and the finished process's output (stderr).
fn first_line_then_close(mut cmd: Command) -> (String, Output) {
    let mut child = cmd.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    let mut line = String::new();
    {
        let mut reader = BufReader::new(child.stdout.take().unwrap());
        reader.read_line(&mut line).unwrap();
    } // The read end is closed here: every later write of the child meets EPIPE.
    (line, child.wait_with_output().unwrap())
}

/// A file in `dir` that is open for reading only: writing to it as stdout fails with EBADF.
fn unwritable_stdout(dir: &Path) -> Stdio {
    let p = dir.join("read-only-stdout");
    std::fs::write(&p, b"").unwrap();
    Stdio::from(File::open(&p).unwrap())
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn npy_rows(path: &Path) -> usize {
    gtpfa::io::read_graspnet_npy(&std::fs::read(path).unwrap()).unwrap().len()
}

fn assert_no_panic(out: &Output) {
    assert!(!stderr(out).contains("panicked"), "{}", stderr(out));
}

/// `gtpfa check … | head -1`: the report and the kept set are written whole, the exit is quiet.
#[test]
fn check_into_a_closed_pipe_writes_its_files_and_exits_0() {
    let dir = tempfile::tempdir().unwrap();
    let (report, kept) = (dir.path().join("r.json"), dir.path().join("k.npy"));
    let mut cmd = gtpfa();
    cmd.args(["check", "-n", "20000", "--out"]).arg(&report).arg("--kept").arg(&kept);
    let (line, out) = first_line_then_close(cmd);
    assert!(line.contains("20000 candidates"), "{line}");
    assert_no_panic(&out);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let r = json(&report);
    assert_eq!(r["candidates"].as_array().unwrap().len(), 20000);
    let passed = r["summary"]["passed"].as_u64().unwrap();
    assert!(passed > 0);
    assert_eq!(npy_rows(&kept), usize::try_from(passed).unwrap(), "the kept set matches the report");
}

/// Far more table than a pipe holds (64 KiB): the writes after the reader left surely fail with
/// EPIPE (before, this was a panic and exit 101).
#[test]
fn a_long_table_into_a_closed_pipe_exits_0_without_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let (kept, report) = (dir.path().join("kept.npy"), dir.path().join("filter.json"));
    let mut cmd = gtpfa();
    cmd.args(["filter", "-n", "6000", "--top", "6000", "--out"]).arg(&kept).arg("--report").arg(&report);
    let (line, out) = first_line_then_close(cmd);
    assert!(line.contains("6000 candidates"), "{line}");
    assert_no_panic(&out);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let r = json(&report);
    let rows = r["candidates"].as_array().unwrap();
    assert_eq!(rows.len(), 6000);
    let kept_in_report = rows.iter().filter(|c| matches!(c["verdict"].as_str(), Some("keep" | "buffer"))).count();
    assert_eq!(npy_rows(&kept), kept_in_report, "the kept set matches the report");

    let (line, out) = first_line_then_close({
        let mut c = gtpfa();
        c.arg("tasks");
        c
    });
    assert!(!line.is_empty());
    assert_no_panic(&out);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
}

/// A stdout that cannot be written (as `> /dev/full`, without touching a system path): exit 1
/// with the reason on stderr, after the results files are written whole.
#[test]
fn an_unwritable_stdout_is_exit_1_with_a_message() {
    let dir = tempfile::tempdir().unwrap();
    let (report, kept) = (dir.path().join("r.json"), dir.path().join("k.npy"));
    let out = gtpfa()
        .args(["check", "-n", "500", "--out"])
        .arg(&report)
        .arg("--kept")
        .arg(&kept)
        .stdout(unwritable_stdout(dir.path()))
        .output()
        .unwrap();
    assert_no_panic(&out);
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    assert!(stderr(&out).contains("cannot write to stdout"), "{}", stderr(&out));
    assert_eq!(json(&report)["candidates"].as_array().unwrap().len(), 500);
    assert!(npy_rows(&kept) > 0);

    for args in [&["tasks"][..], &["grippers"], &["grippers", "--show", "panda"]] {
        let out = gtpfa().args(args).stdout(unwritable_stdout(dir.path())).output().unwrap();
        assert_no_panic(&out);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {}", stderr(&out));
        assert!(stderr(&out).contains("cannot write to stdout"), "{args:?}: {}", stderr(&out));
    }
}

#[test]
fn help_documents_the_exit_codes_of_a_closed_stdout() {
    let out = gtpfa().arg("--help").output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("a closed stdout") && text.contains("quietly with 0"), "{text}");
}

/// splitmix64: seeded delays without a dependency.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    fn below(&mut self, n: u64) -> u64 {
        self.next() % n.max(1)
    }
}

fn temporaries(dir: &Path) -> Vec<PathBuf> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.file_name().unwrap().to_string_lossy().starts_with(".gtpfa-"))
        .collect()
}

fn sample(out: &Path, n: usize, seed: u64) -> Command {
    let mut c = gtpfa();
    c.args(["sample", "--task", "pick-cube", "-n", &n.to_string(), "--seed", &seed.to_string(), "-o"])
        .arg(out)
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    c
}

/// `gtpfa sample -n 300000` (a 20 MB .npy, about half a second) SIGKILLed at seeded delays: the
/// target is always the old complete file or the new complete one, and the temporaries the
/// killed runs left are gone after the next run once they are stale (the rule of
/// `output::remove_stale_temporaries`: unlocked and untouched for 5 minutes; here aged by hand).
#[test]
fn sigkill_during_a_write_leaves_the_old_or_the_new_file_and_no_temporary_for_good() {
    const N: usize = 300_000;
    let dir = tempfile::tempdir().unwrap();
    let (runs, reference) = (dir.path().join("runs"), dir.path().join("ref"));
    std::fs::create_dir_all(&runs).unwrap();
    std::fs::create_dir_all(&reference).unwrap();

    let t0 = Instant::now();
    assert!(sample(&reference.join("new.npy"), N, 3).status().unwrap().success());
    let full_run = t0.elapsed();
    let new = std::fs::read(reference.join("new.npy")).unwrap();
    assert!(sample(&reference.join("old.npy"), 40, 1).status().unwrap().success());
    let old = std::fs::read(reference.join("old.npy")).unwrap();
    assert_eq!(gtpfa::io::read_graspnet_npy(&new).unwrap().len(), N);
    assert_eq!(gtpfa::io::read_graspnet_npy(&old).unwrap().len(), 40);

    let target = runs.join("out.npy");
    std::fs::write(&target, &old).unwrap();
    let mut rng = Rng(0x5eed_2024);
    let mut replaced = 0;
    for trial in 0..10 {
        let before = temporaries(&runs);
        let mut child = sample(&target, N, 3).spawn().unwrap();
        if trial % 2 == 0 {
            // Anywhere in the run (most land while it samples, before any file exists).
            let ms = rng.below(u64::try_from(full_run.as_millis()).unwrap() * 5 / 4);
            std::thread::sleep(Duration::from_millis(ms));
        } else {
            // Inside the write: once the temporary exists, up to a few milliseconds more (at once
            // in trial 1: writing and syncing 20 MB takes far longer than noticing the file).
            let deadline = Instant::now() + Duration::from_secs(60);
            while temporaries(&runs).len() == before.len()
                && child.try_wait().unwrap().is_none()
                && Instant::now() < deadline
            {
                std::thread::sleep(Duration::from_micros(200));
            }
            let us = rng.below(4000);
            std::thread::sleep(Duration::from_micros(if trial == 1 { 0 } else { us }));
        }
        let _ = child.kill(); // SIGKILL; an error means it had already exited
        child.wait().unwrap();
        let got = std::fs::read(&target).unwrap();
        assert!(
            got == old || got == new,
            "trial {trial}: out.npy is neither the old nor the new file ({} bytes)",
            got.len()
        );
        if got == new {
            replaced += 1;
            std::fs::write(&target, &old).unwrap();
        }
    }
    let stale = temporaries(&runs);
    eprintln!("10 kills: {replaced} after the rename, {} mid-write (temporaries left behind)", stale.len());
    assert!(!stale.is_empty(), "no kill landed inside a write: the test tested nothing");

    // A fresh temporary may belong to a writer that does not lock: the next run keeps it.
    assert!(sample(&target, 40, 1).status().unwrap().success());
    assert_eq!(temporaries(&runs).len(), stale.len(), "young temporaries are kept");
    // Five minutes on, nobody holds them: the next successful run removes them.
    for p in &stale {
        File::options()
            .write(true)
            .open(p)
            .unwrap()
            .set_modified(SystemTime::now() - Duration::from_secs(3600))
            .unwrap();
    }
    assert!(sample(&target, N, 3).status().unwrap().success());
    assert_eq!(std::fs::read(&target).unwrap(), new);
    let names: Vec<_> = std::fs::read_dir(&runs).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(names, vec![std::ffi::OsString::from("out.npy")], "no temporary left");
}
