//! Just enough of the Chrome DevTools protocol to test the replay page in a
//! real headless Chromium: launch it on a fresh profile, attach to a page,
//! evaluate script, take PNG screenshots, click, and collect every console
//! error and uncaught exception the page produced.

use anyhow::{anyhow, bail, Context, Result};
use base64::Engine as _;
use serde_json::{json, Value};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use tungstenite::stream::MaybeTlsStream;
use tungstenite::{Message, WebSocket};

/// Debian's Chromium (`apt-get install chromium`; `.ci/run` installs it).
pub const CHROMIUM: &str = "/usr/bin/chromium";

/// The browser, with one page attached; killed on drop.
pub struct Browser {
    child: Child,
    ws: WebSocket<MaybeTlsStream<TcpStream>>,
    /// The page's session (flat mode: commands carry it).
    session: String,
    next_id: u64,
    /// The page's events seen so far (console, log, exceptions).
    events: Vec<Value>,
}

/// A decoded screenshot: `width × height` RGB pixels, row by row.
pub struct Shot {
    pub width: usize,
    pub height: usize,
    pub rgb: Vec<[u8; 3]>,
    /// The PNG as Chromium sent it.
    pub png: Vec<u8>,
}

impl Shot {
    pub fn pixel(&self, x: usize, y: usize) -> [u8; 3] {
        self.rgb[y * self.width + x]
    }
}

/// Fails with a message naming the package when Chromium is not installed.
pub fn require_chromium() -> Result<()> {
    if Path::new(CHROMIUM).is_file() {
        Ok(())
    } else {
        bail!(
            "the browser test needs headless Chromium at {CHROMIUM}: install the Debian package \
             `chromium` (apt-get install -y chromium; .ci/run does)"
        )
    }
}

impl Browser {
    /// Starts Chromium headless on a fresh profile under `profile` with a
    /// `width × height` viewport at device scale 1.
    pub fn launch(profile: &Path, width: u32, height: u32) -> Result<Browser> {
        require_chromium()?;
        if profile.exists() {
            std::fs::remove_dir_all(profile)?;
        }
        std::fs::create_dir_all(profile)?;
        let log = std::fs::File::create(profile.join("chromium.stderr"))?;
        let child = Command::new(CHROMIUM)
            .args([
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                // WebGL on SwiftShader without the deprecation warning.
                "--enable-unsafe-swiftshader",
                "--disable-quic",
                "--no-first-run",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                "--remote-debugging-port=0",
                "--force-device-scale-factor=1",
            ])
            .arg(format!("--user-data-dir={}", profile.display()))
            .arg(format!("--window-size={width},{height}"))
            .arg("about:blank")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(log)
            .spawn()
            .with_context(|| format!("cannot start {CHROMIUM}"))?;
        let mut b = Browser {
            ws: connect(profile)?,
            child,
            session: String::new(),
            next_id: 0,
            events: Vec::new(),
        };
        let target = b.call("Target.createTarget", json!({ "url": "about:blank" }))?;
        let attached = b.call(
            "Target.attachToTarget",
            json!({ "targetId": target["targetId"], "flatten": true }),
        )?;
        b.session = attached["sessionId"]
            .as_str()
            .ok_or_else(|| anyhow!("no sessionId: {attached}"))?
            .to_string();
        for m in ["Runtime.enable", "Log.enable", "Page.enable"] {
            b.call(m, json!({}))?;
        }
        b.call(
            "Emulation.setDeviceMetricsOverride",
            json!({ "width": width, "height": height, "deviceScaleFactor": 1, "mobile": false }),
        )?;
        Ok(b)
    }

    /// Sends one command (to the page once attached) and waits for its answer.
    pub fn call(&mut self, method: &str, params: Value) -> Result<Value> {
        self.next_id += 1;
        let id = self.next_id;
        let mut msg = json!({ "id": id, "method": method, "params": params });
        if !self.session.is_empty() {
            msg["sessionId"] = json!(self.session);
        }
        self.ws.send(Message::text(msg.to_string()))?;
        let deadline = Instant::now() + Duration::from_secs(60);
        loop {
            if Instant::now() > deadline {
                bail!("{method}: no answer within 60 s");
            }
            let text = match self.ws.read() {
                Ok(Message::Text(t)) => t,
                Ok(_) => continue,
                Err(tungstenite::Error::Io(e))
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) =>
                {
                    continue
                }
                Err(e) => return Err(e).context(method.to_string()),
            };
            let v: Value = serde_json::from_str(text.as_str())?;
            if v["id"] == id {
                if let Some(e) = v.get("error") {
                    bail!("{method}: {e}");
                }
                return Ok(v["result"].clone());
            }
            if v.get("method").is_some() && v["sessionId"] == json!(self.session) {
                self.events.push(v);
            }
        }
    }

    /// Evaluates `expr` in the page (awaiting a promise) and returns its value.
    pub fn eval(&mut self, expr: &str) -> Result<Value> {
        let r = self.call(
            "Runtime.evaluate",
            json!({ "expression": expr, "awaitPromise": true, "returnByValue": true }),
        )?;
        if let Some(e) = r.get("exceptionDetails") {
            bail!("`{expr}` threw: {e}");
        }
        Ok(r["result"]["value"].clone())
    }

    /// Loads `url` and waits until `ready` (an expression) is true, at most
    /// `limit`; returns how long that took.
    pub fn open(&mut self, url: &str, ready: &str, limit: Duration) -> Result<Duration> {
        let t0 = Instant::now();
        self.call("Page.navigate", json!({ "url": url }))?;
        loop {
            if self.eval(&format!("!!({ready})"))? == json!(true) {
                return Ok(t0.elapsed());
            }
            let errors = self.errors();
            if !errors.is_empty() {
                bail!("{url}: errors before it was ready:\n{}", errors.join("\n"));
            }
            if t0.elapsed() > limit {
                bail!("{url}: `{ready}` still false after {limit:?}");
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// A screenshot of the viewport.
    pub fn screenshot(&mut self) -> Result<Shot> {
        let r = self.call("Page.captureScreenshot", json!({ "format": "png" }))?;
        let b64 = r["data"].as_str().ok_or_else(|| anyhow!("no data"))?;
        let png = base64::engine::general_purpose::STANDARD.decode(b64)?;
        let mut decoder = png::Decoder::new(std::io::Cursor::new(png.clone()));
        decoder.set_transformations(png::Transformations::normalize_to_color8());
        let mut reader = decoder.read_info()?;
        let mut buf = vec![0; reader.output_buffer_size().unwrap_or(0)];
        let info = reader.next_frame(&mut buf)?;
        let channels = match info.color_type {
            png::ColorType::Rgb => 3,
            png::ColorType::Rgba => 4,
            other => bail!("screenshot in {other:?}"),
        };
        let rgb = buf[..info.buffer_size()]
            .chunks_exact(channels)
            .map(|p| [p[0], p[1], p[2]])
            .collect();
        Ok(Shot {
            width: info.width as usize,
            height: info.height as usize,
            rgb,
            png,
        })
    }

    /// A left click at viewport position (x, y).
    pub fn click(&mut self, x: f64, y: f64) -> Result<()> {
        for (kind, buttons) in [("mouseMoved", 0), ("mousePressed", 1), ("mouseReleased", 0)] {
            self.call(
                "Input.dispatchMouseEvent",
                json!({ "type": kind, "x": x, "y": y, "button": "left", "buttons": buttons, "clickCount": 1 }),
            )?;
        }
        Ok(())
    }

    /// Every console error, failed `console.assert`, error log entry and
    /// uncaught exception of the page so far, one line each.
    pub fn errors(&self) -> Vec<String> {
        self.events
            .iter()
            .filter_map(|e| {
                let p = &e["params"];
                match e["method"].as_str()? {
                    "Runtime.exceptionThrown" => Some(format!(
                        "exception: {}",
                        p["exceptionDetails"]["exception"]["description"]
                            .as_str()
                            .unwrap_or_else(|| p["exceptionDetails"]["text"]
                                .as_str()
                                .unwrap_or("?"))
                    )),
                    "Runtime.consoleAPICalled"
                        if matches!(p["type"].as_str(), Some("error" | "assert")) =>
                    {
                        Some(format!("console.{}: {}", p["type"], p["args"]))
                    }
                    "Log.entryAdded" if p["entry"]["level"] == "error" => {
                        Some(format!("log: {}", p["entry"]["text"]))
                    }
                    _ => None,
                }
            })
            .collect()
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Chromium writes its DevTools port and browser path to
/// `<profile>/DevToolsActivePort` once it listens.
fn connect(profile: &Path) -> Result<WebSocket<MaybeTlsStream<TcpStream>>> {
    let file: PathBuf = profile.join("DevToolsActivePort");
    let deadline = Instant::now() + Duration::from_secs(30);
    let (port, path) = loop {
        if let Ok(text) = std::fs::read_to_string(&file) {
            let mut lines = text.lines();
            if let (Some(port), Some(path)) = (lines.next(), lines.next()) {
                break (port.trim().to_string(), path.trim().to_string());
            }
        }
        if Instant::now() > deadline {
            let log = std::fs::read_to_string(profile.join("chromium.stderr")).unwrap_or_default();
            bail!("Chromium wrote no {} within 30 s:\n{log}", file.display());
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let (ws, _) = tungstenite::connect(format!("ws://127.0.0.1:{port}{path}"))
        .context("DevTools websocket")?;
    if let MaybeTlsStream::Plain(s) = ws.get_ref() {
        s.set_read_timeout(Some(Duration::from_secs(1)))?;
    }
    Ok(ws)
}
