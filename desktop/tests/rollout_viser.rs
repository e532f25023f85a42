//! `gtpfa rollout --viser HOST:PORT`: the worker serves viser's viewer on that address while
//! the run goes, and a port in use is a warning, not a failed run. Real SAPIEN episodes
//! (PickCube, 1 grasp x 1 trial). The scene's content over viser's websocket protocol is checked
//! by `desktop/sapien/tests/test_live_view.py`.

mod rollout_support;

use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::path::Path;
use std::time::{Duration, Instant};

use rollout_support::*;

fn one_grasp(dir: &Path) -> std::path::PathBuf {
    write_candidates(dir, "pick.npy", &[top_down([0.0, 0.0, 0.0], [0.0, 1.0, 0.0], 0.06)])
}

/// viser's HTTP answer on `port` (its page), if a server answers.
fn viewer_page(port: u16) -> Option<String> {
    let mut s = TcpStream::connect_timeout(&([127, 0, 0, 1], port).into(), Duration::from_millis(200)).ok()?;
    s.set_read_timeout(Some(Duration::from_secs(2))).ok()?;
    s.write_all(b"GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n").ok()?;
    let mut buf = Vec::new();
    let _ = s.take(64 * 1024).read_to_end(&mut buf);
    Some(String::from_utf8_lossy(&buf).into_owned())
}

#[test]
fn worker_serves_the_live_view_while_the_run_goes() {
    require_simulator();
    let dir = tempfile::tempdir().unwrap();
    let cands = one_grasp(dir.path());
    let out = dir.path().join("pick.jsonl");
    let port = TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let mut child = gtpfa()
        .args(["rollout", "--task", "pick-cube", "--candidates"])
        .arg(&cands)
        .args(["-k", "1", "--workers", "1", "--viser", &format!("127.0.0.1:{port}"), "--out"])
        .arg(&out)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    let mut page = None;
    while child.try_wait().unwrap().is_none() && start.elapsed() < Duration::from_secs(300) {
        if let Some(p) = viewer_page(port) {
            page = Some(p);
            break;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    let page = page.unwrap_or_else(|| panic!("nothing answered on 127.0.0.1:{port} during the run:\n{err}"));
    assert!(page.starts_with("HTTP/1.1 200"), "{page:.200}");
    assert!(page.to_lowercase().contains("viser"), "not viser's page: {page:.400}");
    assert_eq!(records(&out).len(), 1);
    assert!(viewer_page(port).is_none(), "the server stops with the worker");
}

#[test]
fn a_port_in_use_is_a_warning_and_the_run_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    let cands = one_grasp(dir.path());
    let out = dir.path().join("pick.jsonl");
    let busy = TcpListener::bind("127.0.0.1:0").unwrap();
    let port = busy.local_addr().unwrap().port();
    let o = rollout("pick-cube", &cands, &out, 1, 1, &["--viser", &format!("127.0.0.1:{port}")]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains(&format!("warning: worker: live view: cannot listen on 127.0.0.1:{port}")),
        "no clear message about the busy port:\n{err}"
    );
    assert!(err.contains("runs without a live view"), "{err}");
    let recs = records(&out);
    assert_eq!(recs.len(), 1);
    assert!(recs[0].is_ok(), "{}", describe(&recs));
    drop(busy);
}

#[test]
fn a_bad_address_is_refused_before_anything_runs() {
    let dir = tempfile::tempdir().unwrap();
    let cands = one_grasp(dir.path());
    let out = dir.path().join("pick.jsonl");
    let o = gtpfa()
        .args(["rollout", "--task", "pick-cube", "--candidates"])
        .arg(&cands)
        .args(["-k", "1", "--viser", "8081", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("--viser `8081`: expected HOST:PORT"), "{err}");
    assert!(!out.exists(), "nothing written");
}
