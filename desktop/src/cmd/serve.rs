//! `gtpfa serve`: a small static file server for the inspector's web page (`wasm/web/`).
//!
//! GET and HEAD only, one thread per connection, no directory listings, nothing outside the
//! served folder. Enough to open the page locally; any static server works as well.

use std::io::{BufRead, BufReader, Write};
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

/// Maps a request path to a file under `root`, refusing anything that leaves it.
fn resolve(root: &Path, request_path: &str) -> Option<PathBuf> {
    let path = request_path.split(['?', '#']).next().unwrap_or("/");
    let mut out = root.to_path_buf();
    for c in Path::new(path.trim_start_matches('/')).components() {
        match c {
            Component::Normal(part) => out.push(part),
            Component::CurDir => {}
            _ => return None,
        }
    }
    if out.is_dir() {
        out.push("index.html");
    }
    Some(out)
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

fn handle(root: &Path, mut stream: TcpStream) -> std::io::Result<()> {
    let mut line = String::new();
    BufReader::new(&stream).read_line(&mut line)?;
    let mut words = line.split_whitespace();
    let (method, path) = (words.next().unwrap_or(""), words.next().unwrap_or("/"));
    let head = method == "HEAD";
    if method != "GET" && !head {
        return respond(&mut stream, "405 Method Not Allowed", "text/plain", b"only GET and HEAD\n", false);
    }
    match resolve(root, path).and_then(|p| std::fs::read(&p).ok().map(|b| (p, b))) {
        Some((p, body)) => respond(&mut stream, "200 OK", content_type(&p), &body, head),
        None => respond(&mut stream, "404 Not Found", "text/plain", format!("not found: {path}\n").as_bytes(), head),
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
        assert_eq!(resolve(root, "/pkg/a.js?v=1"), Some(PathBuf::from("/srv/page/pkg/a.js")));
        assert_eq!(resolve(root, "/../etc/passwd"), None, "a parent component escaped the root");
        assert_eq!(content_type(Path::new("x.wasm")), "application/wasm");
    }
}
