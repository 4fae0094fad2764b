//! Just enough HTTP/1.1 for the live view, on std threads (a browser or
//! two, not a web service): `GET /` the page, `GET /events` the
//! Server-Sent Events stream, `GET /state` the snapshot as JSON. Bound to
//! 127.0.0.1 only; one thread per connection; every read and write has a
//! timeout.

use super::Hub;
use crate::{Result, ViewerError};
use std::io::{BufRead, BufReader, Read, Write};
use std::net::{Ipv4Addr, SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::RecvTimeoutError;
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Longest wait for a request's head, and for one write to a browser.
const IO_LIMIT: Duration = Duration::from_secs(10);
/// Largest request head accepted.
const MAX_HEAD: usize = 16 * 1024;
/// A comment on an idle stream this often keeps proxies and the browser
/// from timing it out.
const KEEPALIVE: Duration = Duration::from_secs(15);
/// How often a stream thread looks at the stop flag.
const POLL: Duration = Duration::from_millis(250);

/// The listening server; dropping it stops accepting and ends every stream.
pub(crate) struct Server {
    addr: SocketAddr,
    stop: Arc<AtomicBool>,
    accept: Option<JoinHandle<()>>,
}

impl Server {
    /// Binds 127.0.0.1:`port` (0: any free port) and serves `html` and `hub`.
    pub(crate) fn start(port: u16, html: String, hub: Arc<Hub>) -> Result<Server> {
        let listener = TcpListener::bind((Ipv4Addr::LOCALHOST, port))
            .map_err(|e| ViewerError::Network(format!("cannot listen on 127.0.0.1:{port}: {e}")))?;
        let addr = listener
            .local_addr()
            .map_err(|e| ViewerError::Network(format!("127.0.0.1:{port}: {e}")))?;
        let stop = Arc::new(AtomicBool::new(false));
        let html: Arc<[u8]> = html.into_bytes().into();
        let flag = stop.clone();
        let accept = std::thread::Builder::new()
            .name("live-http".into())
            .spawn(move || {
                for conn in listener.incoming() {
                    if flag.load(Ordering::Relaxed) {
                        break;
                    }
                    let Ok(conn) = conn else { continue };
                    let (html, hub, flag) = (html.clone(), hub.clone(), flag.clone());
                    let _ = std::thread::Builder::new()
                        .name("live-conn".into())
                        .spawn(move || {
                            let _ = serve(conn, &html, &hub, &flag);
                        });
                }
            })
            .map_err(|e| ViewerError::Network(format!("cannot start the HTTP thread: {e}")))?;
        Ok(Server {
            addr,
            stop,
            accept: Some(accept),
        })
    }

    pub(crate) fn addr(&self) -> SocketAddr {
        self.addr
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        // Wakes the blocking accept so it sees the flag.
        let _ = TcpStream::connect_timeout(&self.addr, Duration::from_secs(1));
        if let Some(t) = self.accept.take() {
            let _ = t.join();
        }
    }
}

/// Reads one request and answers it (the connection closes after it).
fn serve(conn: TcpStream, html: &[u8], hub: &Hub, stop: &AtomicBool) -> std::io::Result<()> {
    conn.set_read_timeout(Some(IO_LIMIT))?;
    conn.set_write_timeout(Some(IO_LIMIT))?;
    let mut reader = BufReader::new(conn.try_clone()?);
    let mut head = Vec::new();
    // The request line and headers, up to the empty line.
    loop {
        let mut line = Vec::new();
        let n = (&mut reader)
            .take((MAX_HEAD - head.len().min(MAX_HEAD)) as u64 + 1)
            .read_until(b'\n', &mut line)?;
        if n == 0 || head.len() + n > MAX_HEAD {
            return respond(
                &conn,
                "431 Request Header Fields Too Large",
                "text/plain",
                b"",
            );
        }
        let blank = line == b"\r\n" || line == b"\n";
        head.extend_from_slice(&line);
        if blank {
            break;
        }
    }
    let text = String::from_utf8_lossy(&head);
    let mut words = text.lines().next().unwrap_or_default().split_whitespace();
    let (method, target) = (words.next().unwrap_or(""), words.next().unwrap_or(""));
    let path = target.split(['?', '#']).next().unwrap_or("");
    if method != "GET" {
        return respond(&conn, "405 Method Not Allowed", "text/plain", b"GET only\n");
    }
    match path {
        "/" | "/index.html" => respond(&conn, "200 OK", "text/html; charset=utf-8", html),
        "/state" => {
            let json = serde_json::to_vec(&hub.snapshot()).unwrap_or_default();
            respond(&conn, "200 OK", "application/json", &json)
        }
        "/events" => stream(conn, hub, stop),
        _ => respond(&conn, "404 Not Found", "text/plain", b"not found\n"),
    }
}

fn respond(mut conn: &TcpStream, status: &str, kind: &str, body: &[u8]) -> std::io::Result<()> {
    write!(
        conn,
        "HTTP/1.1 {status}\r\nContent-Type: {kind}\r\nContent-Length: {}\r\n\
         Cache-Control: no-store\r\nConnection: close\r\n\r\n",
        body.len()
    )?;
    conn.write_all(body)?;
    conn.flush()
}

/// The event stream: the snapshot, then every update, until the browser
/// goes, falls too far behind (its queue is dropped by the hub), or the
/// server stops.
fn stream(mut conn: TcpStream, hub: &Hub, stop: &AtomicBool) -> std::io::Result<()> {
    let rx = hub.subscribe();
    conn.write_all(
        b"HTTP/1.1 200 OK\r\nContent-Type: text/event-stream\r\nCache-Control: no-store\r\n\
          Connection: close\r\n\r\nretry: 1000\n\n",
    )?;
    let mut quiet_since = Instant::now();
    while !stop.load(Ordering::Relaxed) {
        match rx.recv_timeout(POLL) {
            Ok(event) => {
                conn.write_all(event.as_bytes())?;
                quiet_since = Instant::now();
            }
            Err(RecvTimeoutError::Timeout) if quiet_since.elapsed() >= KEEPALIVE => {
                conn.write_all(b": keep-alive\n\n")?;
                quiet_since = Instant::now();
            }
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => break,
        }
    }
    conn.flush()
}
