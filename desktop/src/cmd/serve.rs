//! `gtpfa serve`: a small static file server for the inspector's web page (`wasm/web/`).
//!
//! GET and HEAD only, one thread per connection, no directory listings, nothing outside the
//! served folder. Enough to open the page locally; any static server works as well.

use std::fs::File;
use std::io::{BufRead, BufReader, Read, Write};
use std::net::{TcpListener, TcpStream};
use std::path::{Component, Path, PathBuf};

use anyhow::{Context, Result};

use crate::inputs;
use crate::stdout::outln;

/// Arguments of `gtpfa serve`.
#[derive(Debug, clap::Args)]
#[command(after_help = "Build the page first with scripts/build-web.sh (or run `scripts/build-web.sh --serve`).")]
pub struct Args {
    /// Folder to serve.
    #[arg(long, default_value = "wasm/web")]
    pub dir: PathBuf,
    /// Port (0: any free port; the URL is printed).
    #[arg(long, short = 'p', default_value_t = 8080)]
    pub port: u16,
    /// Address to listen on.
    #[arg(long, default_value = "127.0.0.1")]
    pub bind: String,
}

/// The content type of a file by its extension.
fn content_type(path: &Path) -> &'static str {
    match path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
        Some("html") => "text/html; charset=utf-8",
        Some("js" | "mjs") => "text/javascript; charset=utf-8",
        Some("wasm") => "application/wasm",
        Some("css") => "text/css; charset=utf-8",
        Some("json") => "application/json",
        Some("png") => "image/png",
        Some("svg") => "image/svg+xml",
        Some("txt" | "md" | "toml" | "yaml" | "yml") => "text/plain; charset=utf-8",
        _ => "application/octet-stream",
    }
}

/// How long a connection may sit idle (reading the request or taking the response) before it is dropped.
const IO_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(10);
/// The most request-head bytes (request line and headers) read from a client.
const MAX_HEAD: u64 = 16 * 1024;

/// Why a request path maps to no file.
#[derive(Debug, PartialEq, Eq)]
enum Refusal {
    /// A malformed `%` escape, a decoded path that is not UTF-8, or a NUL byte: 400.
    BadRequest,
    /// A `..`, root or drive component that would leave the served folder: 403.
    Forbidden,
}

/// Percent-decodes `s` (`%XX` to the byte XX; multi-byte UTF-8 is a run of escapes). A `%` not
/// followed by two hex digits, or bytes that are not UTF-8 once decoded, give `None`.
fn percent_decode(s: &str) -> Option<String> {
    fn hex(b: u8) -> Option<u8> {
        match b {
            b'0'..=b'9' => Some(b - b'0'),
            b'a'..=b'f' => Some(b - b'a' + 10),
            b'A'..=b'F' => Some(b - b'A' + 10),
            _ => None,
        }
    }
    let bytes = s.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let hi = hex(*bytes.get(i + 1)?)?;
            let lo = hex(*bytes.get(i + 2)?)?;
            out.push(hi << 4 | lo);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    String::from_utf8(out).ok()
}

/// Maps a request path to a file under `root`, refusing anything that leaves it.
///
/// The path is decoded first and checked after, so encoded `%2e%2e` and `%2f` are refused as
/// plainly written `..` and `/` are. Containment is by components, not by resolving links: a
/// symbolic link placed inside the folder (as scripts/e2e.sh does) is followed.
fn resolve(root: &Path, request_path: &str) -> Result<PathBuf, Refusal> {
    let path = request_path.split(['?', '#']).next().unwrap_or("/");
    let path = percent_decode(path).ok_or(Refusal::BadRequest)?;
    if path.contains('\0') {
        return Err(Refusal::BadRequest);
    }
    let mut out = root.to_path_buf();
    for c in Path::new(path.trim_start_matches('/')).components() {
        match c {
            Component::Normal(part) => out.push(part),
            Component::CurDir => {}
            Component::ParentDir | Component::RootDir | Component::Prefix(_) => return Err(Refusal::Forbidden),
        }
    }
    if out.is_dir() {
        out.push("index.html");
    }
    Ok(out)
}

fn respond(stream: &mut TcpStream, status: &str, kind: &str, body: &[u8], head: bool) -> std::io::Result<()> {
    write!(
        stream,
        "HTTP/1.1 {status}\r\nContent-Type: {kind}\r\nContent-Length: {}\r\nCache-Control: no-cache\r\nConnection: close\r\n\r\n",
        body.len()
    )?;
    if !head {
        stream.write_all(body)?;
    }
    stream.flush()
}

/// Sends `file` (of `len` bytes) in chunks, never holding more than one chunk in memory;
/// `gzipped`: the file is the gzip of the resource (`Content-Encoding: gzip`).
fn respond_file(
    stream: &mut TcpStream,
    kind: &str,
    file: File,
    len: u64,
    head: bool,
    gzipped: bool,
) -> std::io::Result<()> {
    let encoding = if gzipped { "Content-Encoding: gzip\r\n" } else { "" };
    write!(
        stream,
        "HTTP/1.1 200 OK\r\nContent-Type: {kind}\r\nContent-Length: {len}\r\n{encoding}Vary: Accept-Encoding\r\nCache-Control: no-cache\r\nConnection: close\r\n\r\n"
    )?;
    if !head {
        let mut file = file.take(len);
        let mut buf = vec![0u8; 64 * 1024];
        loop {
            let n = file.read(&mut buf)?;
            if n == 0 {
                break;
            }
            stream.write_all(&buf[..n])?;
        }
    }
    stream.flush()
}

/// The precompressed `path.gz` beside `path` (as scripts/build-web.sh writes for the page's
/// wasm), when it is a regular file at least as new as `path`: a stale one is never sent.
fn gzipped_sibling(path: &Path) -> Option<(File, u64)> {
    let mut name = path.file_name()?.to_os_string();
    name.push(".gz");
    let gz = path.with_file_name(name);
    let modified = |p: &Path| std::fs::metadata(p).and_then(|m| m.modified()).ok();
    if modified(&gz)? < modified(path)? {
        return None;
    }
    open_file(&gz)
}

/// Opens the regular file at `path` with its length, or `None` when there is none.
fn open_file(path: &Path) -> Option<(File, u64)> {
    let file = File::open(path).ok()?;
    let meta = file.metadata().ok()?;
    meta.is_file().then_some((file, meta.len()))
}

fn handle(root: &Path, mut stream: TcpStream) -> std::io::Result<()> {
    stream.set_read_timeout(Some(IO_TIMEOUT))?;
    stream.set_write_timeout(Some(IO_TIMEOUT))?;
    let mut reader = BufReader::new((&stream).take(MAX_HEAD));
    let mut line = String::new();
    reader.read_line(&mut line)?;
    // Read the rest of the head, so that closing the socket does not reset it under the response.
    let mut header = String::new();
    let mut accepts_gzip = false;
    while reader.read_line(&mut header)? > 0 && !header.trim().is_empty() {
        if let Some((name, value)) = header.split_once(':')
            && name.trim().eq_ignore_ascii_case("accept-encoding")
        {
            accepts_gzip |= value.split(',').any(|e| e.split(';').next().is_some_and(|e| e.trim() == "gzip"));
        }
        header.clear();
    }
    drop(reader);
    let mut words = line.split_whitespace();
    let (method, path) = (words.next().unwrap_or(""), words.next().unwrap_or("/"));
    let head = method == "HEAD";
    if method != "GET" && !head {
        return respond(&mut stream, "405 Method Not Allowed", "text/plain", b"only GET and HEAD\n", false);
    }
    match resolve(root, path) {
        Err(Refusal::BadRequest) => respond(&mut stream, "400 Bad Request", "text/plain", b"bad request path\n", head),
        Err(Refusal::Forbidden) => respond(&mut stream, "403 Forbidden", "text/plain", b"forbidden\n", head),
        Ok(p) => match open_file(&p) {
            Some((file, len)) => match gzipped_sibling(&p).filter(|_| accepts_gzip) {
                Some((gz, gz_len)) => respond_file(&mut stream, content_type(&p), gz, gz_len, head, true),
                None => respond_file(&mut stream, content_type(&p), file, len, head, false),
            },
            None => {
                respond(&mut stream, "404 Not Found", "text/plain", format!("not found: {path}\n").as_bytes(), head)
            }
        },
    }
}

/// Runs `gtpfa serve` until interrupted.
pub fn run(a: &Args) -> Result<()> {
    if !a.dir.join("index.html").is_file() {
        return inputs::bad(format!(
            "{}: no index.html here (build the page with scripts/build-web.sh)",
            a.dir.display()
        ));
    }
    if !a.dir.join("pkg").is_dir() {
        eprintln!("warning: {}/pkg is missing; build the page with scripts/build-web.sh", a.dir.display());
    }
    let listener = TcpListener::bind((a.bind.as_str(), a.port))
        .with_context(|| format!("cannot listen on {}:{}", a.bind, a.port))?;
    let addr = listener.local_addr()?;
    outln!("serving {} at http://{addr}/  (Ctrl-C to stop)", a.dir.display())?;
    crate::stdout::flush()?;
    let root = a.dir.clone();
    for stream in listener.incoming() {
        let Ok(stream) = stream else { continue };
        let root = root.clone();
        std::thread::spawn(move || {
            if let Err(e) = handle(&root, stream) {
                eprintln!("serve: {e}");
            }
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_stay_inside_the_root() {
        let root = Path::new("/srv/page");
        assert_eq!(resolve(root, "/pkg/a.js?v=1"), Ok(PathBuf::from("/srv/page/pkg/a.js")));
        assert_eq!(resolve(root, "/../etc/passwd"), Err(Refusal::Forbidden), "a parent component escaped the root");
        assert_eq!(resolve(root, "/%2e%2e/etc/passwd"), Err(Refusal::Forbidden));
        assert_eq!(resolve(root, "/a/..%2f..%2fetc"), Err(Refusal::Forbidden));
        assert_eq!(resolve(root, "/%2fetc/passwd"), Ok(PathBuf::from("/srv/page/etc/passwd")));
        assert_eq!(resolve(root, "/a%00b"), Err(Refusal::BadRequest));
        assert_eq!(content_type(Path::new("x.wasm")), "application/wasm");
    }

    #[test]
    fn percent_decoding() {
        assert_eq!(percent_decode("/a%20b.txt").as_deref(), Some("/a b.txt"));
        assert_eq!(percent_decode("/%C3%BC.txt").as_deref(), Some("/\u{fc}.txt"));
        assert_eq!(percent_decode("/%c3%bc").as_deref(), Some("/\u{fc}"));
        assert_eq!(percent_decode("/plain+text").as_deref(), Some("/plain+text"));
        assert_eq!(percent_decode("/%zz"), None);
        assert_eq!(percent_decode("/%4"), None);
        assert_eq!(percent_decode("/%"), None);
        assert_eq!(percent_decode("/%C3"), None, "a lone UTF-8 lead byte");
        assert_eq!(percent_decode("/%FF"), None);
    }
}
