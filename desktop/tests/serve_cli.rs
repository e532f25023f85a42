//! `gtpfa serve`: decoded paths, no way out of the served folder, whole large files.

#![allow(clippy::unwrap_used)]

use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The server process, killed when dropped (also when a test fails).
struct Server(Child, u16);

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

fn start(dir: &std::path::Path) -> Server {
    let port = free_port();
    let child = Command::new(assert_cmd::cargo::cargo_bin("gtpfa"))
        .args(["serve", "--port", &port.to_string(), "--dir"])
        .arg(dir)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let server = Server(child, port);
    let deadline = Instant::now() + Duration::from_secs(20);
    while TcpStream::connect(("127.0.0.1", port)).is_err() {
        assert!(Instant::now() < deadline, "gtpfa serve never accepted on port {port}");
        std::thread::sleep(Duration::from_millis(50));
    }
    server
}

/// One HTTP/1.0 GET with `headers` (each ending in CRLF): the response head and body.
fn request(server: &Server, path: &str, headers: &str) -> (String, Vec<u8>) {
    let mut s = TcpStream::connect(("127.0.0.1", server.1)).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    write!(s, "GET {path} HTTP/1.0\r\nHost: localhost\r\n{headers}\r\n").unwrap();
    let mut raw = Vec::new();
    s.read_to_end(&mut raw).unwrap();
    let split = raw.windows(4).position(|w| w == b"\r\n\r\n").expect("a response head");
    (String::from_utf8_lossy(&raw[..split]).into_owned(), raw[split + 4..].to_vec())
}

/// One plain GET: the status code and the body (its length checked against the head).
fn get(server: &Server, path: &str) -> (u16, Vec<u8>) {
    let (head, body) = request(server, path, "");
    let code = head.split_whitespace().nth(1).unwrap().parse().unwrap();
    if code == 200 {
        let len: usize =
            head.lines().find_map(|l| l.strip_prefix("Content-Length: ")).expect("a Content-Length").parse().unwrap();
        assert_eq!(len, body.len(), "Content-Length disagrees with the body");
    }
    (code, body)
}

#[test]
fn serves_decoded_paths_and_nothing_outside() {
    let outer = tempfile::tempdir().unwrap();
    let secret = b"top secret";
    std::fs::write(outer.path().join("secret"), secret).unwrap();
    let dir = outer.path().join("site");
    std::fs::create_dir(&dir).unwrap();
    std::fs::write(dir.join("index.html"), "<p>hi</p>").unwrap();
    std::fs::write(dir.join("a b.txt"), "spaced").unwrap();
    std::fs::write(dir.join("ü.txt"), "umlaut").unwrap();
    let big: Vec<u8> = (0..5 * 1024 * 1024u32).map(|i| (i % 251) as u8).collect();
    std::fs::write(dir.join("big.bin"), &big).unwrap();

    let server = start(&dir);
    assert_eq!(get(&server, "/a%20b.txt"), (200, b"spaced".to_vec()));
    assert_eq!(get(&server, "/%C3%BC.txt"), (200, "umlaut".as_bytes().to_vec()));
    assert_eq!(get(&server, "/%c3%bc.txt?v=1"), (200, "umlaut".as_bytes().to_vec()));
    assert_eq!(get(&server, "/"), (200, b"<p>hi</p>".to_vec()));
    for path in ["/../secret", "/%2e%2e/secret", "/..%2fsecret", "/%2E%2E%2Fsecret", "/a/../../secret"] {
        let (code, body) = get(&server, path);
        assert!([400, 403, 404].contains(&code), "{path}: status {code}");
        assert_ne!(body, secret, "{path} served the secret");
    }
    assert_eq!(get(&server, "/%zz").0, 400);
    assert_eq!(get(&server, "/%C3").0, 400, "not UTF-8 once decoded");
    assert_eq!(get(&server, "/a%00b").0, 400);
    assert_eq!(get(&server, "/missing.txt").0, 404);
    let (code, body) = get(&server, "/big.bin");
    assert_eq!(code, 200);
    assert!(body == big, "the 5 MB file came back as {} bytes, or altered", body.len());
    drop(server);
}

/// One GET with `Accept-Encoding: gzip` (after another encoding): the head and the body.
fn get_gzip(server: &Server, path: &str) -> (String, Vec<u8>) {
    request(server, path, "Accept-Encoding: br, gzip;q=0.9\r\n")
}

#[test]
fn a_fresh_precompressed_sibling_is_sent_to_clients_that_accept_gzip() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("index.html"), "<html></html>").unwrap();
    let wasm = dir.path().join("page.wasm");
    std::fs::write(&wasm, b"\0asm plain").unwrap();
    std::thread::sleep(Duration::from_millis(20));
    std::fs::write(dir.path().join("page.wasm.gz"), b"gzip bytes").unwrap();
    let server = start(dir.path());
    let (head, body) = get_gzip(&server, "/page.wasm");
    assert!(head.contains("Content-Encoding: gzip") && head.contains("Content-Type: application/wasm"), "{head}");
    assert_eq!(body, b"gzip bytes");
    // A client that does not ask for gzip gets the file itself.
    assert_eq!(get(&server, "/page.wasm"), (200, b"\0asm plain".to_vec()));
    // A stale .gz (older than the file) is never sent.
    std::thread::sleep(Duration::from_millis(20));
    std::fs::write(&wasm, b"\0asm newer").unwrap();
    let (head, body) = get_gzip(&server, "/page.wasm");
    assert!(!head.contains("Content-Encoding"), "{head}");
    assert_eq!(body, b"\0asm newer");
}
