//! A static file server for the web build: `GET` only, on localhost, a thread a
//! connection.

use std::io::{BufRead, BufReader, Write};
use std::net::{TcpListener, TcpStream};
use std::path::{Path, PathBuf};

/// Serves `dir` on `127.0.0.1:port` until the process ends.
pub fn serve(dir: &Path, port: u16) -> Result<(), String> {
    let listener =
        TcpListener::bind(("127.0.0.1", port)).map_err(|e| format!("port {port}: {e}"))?;
    println!("serving {} on http://127.0.0.1:{port}/", dir.display());
    accept(listener, dir.to_path_buf());
    Ok(())
}

/// Serves `dir` on a free port from a thread of its own; returns the port.
pub fn spawn(dir: &Path) -> Result<u16, String> {
    let listener = TcpListener::bind(("127.0.0.1", 0)).map_err(|e| format!("a free port: {e}"))?;
    let port = listener
        .local_addr()
        .map_err(|e| format!("the server's port: {e}"))?
        .port();
    let dir = dir.to_path_buf();
    std::thread::spawn(move || accept(listener, dir));
    Ok(port)
}

fn accept(listener: TcpListener, dir: PathBuf) {
    for stream in listener.incoming().flatten() {
        let dir = dir.clone();
        std::thread::spawn(move || {
            // (A browser that goes away mid-answer is no error of the server's.)
            let _ = answer(stream, &dir);
        });
    }
}

fn answer(stream: TcpStream, dir: &Path) -> std::io::Result<()> {
    let mut reader = BufReader::new(stream.try_clone()?);
    let mut request = String::new();
    reader.read_line(&mut request)?;
    // The headers, up to the blank line.
    let mut line = String::new();
    while reader.read_line(&mut line)? > 2 {
        line.clear();
    }
    let mut words = request.split_whitespace();
    let (method, target) = (words.next().unwrap_or(""), words.next().unwrap_or("/"));
    let path = target.split(['?', '#']).next().unwrap_or("/");
    let file = match path.trim_start_matches('/') {
        "" => Some(dir.join("index.html")),
        // No way out of the folder.
        relative
            if relative
                .split('/')
                .all(|part| part != ".." && !part.is_empty()) =>
        {
            Some(dir.join(relative))
        }
        _ => None,
    };
    let body = file.as_ref().and_then(|file| std::fs::read(file).ok());
    let mut stream = stream;
    match (method, body) {
        ("GET" | "HEAD", Some(body)) => {
            let kind = content_type(file.as_deref().unwrap_or(dir));
            write!(
                stream,
                "HTTP/1.1 200 OK\r\nContent-Type: {kind}\r\nContent-Length: {}\r\nCache-Control: no-cache\r\nConnection: close\r\n\r\n",
                body.len()
            )?;
            if method == "GET" {
                stream.write_all(&body)?;
            }
        }
        ("GET" | "HEAD", None) => {
            stream.write_all(
                b"HTTP/1.1 404 Not Found\r\nContent-Length: 0\r\nConnection: close\r\n\r\n",
            )?;
        }
        _ => {
            stream.write_all(b"HTTP/1.1 405 Method Not Allowed\r\nContent-Length: 0\r\nConnection: close\r\n\r\n")?;
        }
    }
    stream.flush()
}

/// The content type a browser needs: `application/wasm` for streaming compilation,
/// JavaScript modules as JavaScript.
fn content_type(path: &Path) -> &'static str {
    match path.extension().and_then(|e| e.to_str()) {
        Some("html") => "text/html; charset=utf-8",
        Some("js") => "text/javascript",
        Some("wasm") => "application/wasm",
        Some("png") => "image/png",
        Some("glb") => "model/gltf-binary",
        Some("json") => "application/json",
        Some("css") => "text/css",
        _ => "application/octet-stream",
    }
}
