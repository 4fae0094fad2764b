//! The live view in a real browser against a running mission: the live
//! server (`viewer::LiveServer`, what `cbba-report live` runs) joins the
//! mission's zenoh network with the read-only observer certificate, headless
//! Chromium loads its page over HTTP, then real `cbba-agent` processes (mTLS,
//! fresh mission keys) fly paper-exp2. The test asserts that the page heard
//! every agent, agreed with the server's counts, shows each task in its
//! winner's colour and each agent's marker where its streamed plan puts it,
//! that those plans are the committed trajectories of the agents' result
//! files, and that nothing went to the console as an error.
//!
//! Everything is dropped in reverse order on failure: the browser (killed),
//! the agents (SIGKILL, by the harness), the server.

// Shared with browser.rs, which uses all of it.
#[allow(dead_code)]
mod cdp;

use anyhow::{bail, ensure, Context, Result};
use cbba_results::Trajectory;
use cdp::{require_chromium, Browser, Shot};
use coordinator_free_tests::{config, Mission};
use serde_json::Value;
use std::time::{Duration, Instant};

const WIDTH: u32 = 1280;
const HEIGHT: u32 = 800;
/// Agent markers are 16 px discs; tasks are octahedra of a few pixels.
const MARKER_PX: f64 = 16.0;
const TASK_PX: f64 = 6.0;

/// Polls `expr` in the page until it is true, at most `limit`.
fn wait_for(b: &mut Browser, expr: &str, limit: Duration) -> Result<Duration> {
    let t0 = Instant::now();
    loop {
        if b.eval(&format!("!!({expr})"))? == Value::Bool(true) {
            return Ok(t0.elapsed());
        }
        if t0.elapsed() > limit {
            let status = b.eval("window.live && live.status")?;
            bail!("`{expr}` still false after {limit:?}; the page says {status}");
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

fn hex(c: &str) -> [u8; 3] {
    let v = u32::from_str_radix(c.trim_start_matches('#'), 16).expect("#rrggbb");
    [(v >> 16) as u8, (v >> 8) as u8, v as u8]
}

fn dist2(a: [u8; 3], b: [u8; 3]) -> i32 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (*x as i32 - y as i32).pow(2))
        .sum()
}

/// Screen positions (viewport CSS px) the page reports for `expr(i)`.
fn projected(b: &mut Browser, expr: &str) -> Result<Vec<Option<[f64; 2]>>> {
    Ok(serde_json::from_value(b.eval(expr)?)?)
}

/// The scene's canvas on the page: left, top, right, bottom.
fn canvas(b: &mut Browser) -> Result<[f64; 4]> {
    Ok(serde_json::from_value(b.eval(
        "(() => { const r = document.querySelector('#scene canvas').getBoundingClientRect(); \
         return [r.left, r.top, r.right, r.bottom]; })()",
    )?)?)
}

fn inside(r: [f64; 4], p: [f64; 2], margin: f64) -> bool {
    p[0] >= r[0] + margin && p[1] >= r[1] + margin && p[0] < r[2] - margin && p[1] < r[3] - margin
}

/// Among `palette`, the index nearest to the pixel at `p`.
fn nearest(shot: &Shot, p: [f64; 2], palette: &[[u8; 3]]) -> (usize, [u8; 3]) {
    let got = shot.pixel(p[0] as usize, p[1] as usize);
    let best = (0..palette.len())
        .min_by_key(|&k| dist2(got, palette[k]))
        .unwrap_or(0);
    (best, got)
}

#[test]
fn live_view_of_paper_exp2_in_chromium() -> Result<()> {
    require_chromium()?;
    let mut m = Mission::start("viewer-live-paper-exp2", &config("paper-exp2.toml"))?;
    // Agents stay a little after agreement, so the page sees them agree.
    m.extra_args = vec!["--linger".into(), "3".into()];
    let server = viewer::LiveServer::start(&viewer::LiveOptions {
        config: m.config.clone(),
        keys: Some(m.keys.clone()),
        listen: Vec::new(),
        connect: m.endpoints(),
        port: 0,
    })?;
    let mut b = Browser::launch(&m.out.join("chromium-profile"), WIDTH, HEIGHT)?;
    let first = b.open(
        &server.url(),
        "window.live && live.ready && live.connected && live.events > 0",
        Duration::from_secs(60),
    )?;
    let n = m.n();
    ensure!(
        b.eval("live.messages")? == 0,
        "messages before any agent ran"
    );

    m.spawn_all()?;
    let heard = wait_for(
        &mut b,
        "live.agents.every((a) => a.messages > 0 && a.bidding === false) && live.agreed",
        Duration::from_secs(120),
    )?;
    let status = b.eval("live.status")?;
    let status = status.as_str().unwrap_or_default().to_string();
    ensure!(
        status.starts_with(&format!("live: {n} agents, ")) && status.contains(", agreed"),
        "status line: {status}"
    );
    wait_for(
        &mut b,
        "live.agents.every((a) => a.hasPlan)",
        Duration::from_secs(60),
    )
    .context("every agent's final plan")?;
    for e in m.wait_all(Duration::from_secs(60))? {
        ensure!(
            e.code == Some(0),
            "agent {} exited {:?}: {}",
            e.id,
            e.code,
            e.stderr
        );
    }
    let ids: Vec<usize> = (0..n).collect();
    let results = m.results(&ids)?;

    // The page has what the server heard, message for message.
    let snap = server.snapshot();
    wait_for(
        &mut b,
        &format!("live.messages === {}", snap.messages),
        Duration::from_secs(10),
    )?;
    let page_counts: Vec<u64> =
        serde_json::from_value(b.eval("live.agents.map((a) => a.messages)")?)?;
    let server_counts: Vec<u64> = snap.agents.iter().map(|a| a.messages).collect();
    ensure!(
        page_counts == server_counts,
        "page {page_counts:?}, server {server_counts:?}"
    );
    ensure!(server_counts.iter().all(|&c| c > 0), "{server_counts:?}");
    ensure!(snap.rejected == 0, "{} samples rejected", snap.rejected);

    // The winners shown are the agents' final agreement (their result files).
    let winners: Vec<Option<usize>> = serde_json::from_value(b.eval("live.winners")?)?;
    for (j, t) in m.scenario.tasks.iter().enumerate() {
        for r in &results {
            let v = r
                .tasks
                .iter()
                .find(|v| v.task == t.name)
                .context("task view")?;
            ensure!(
                v.winner == winners[j],
                "task {}: the page shows {:?}, agent {} ended with {:?}",
                t.name,
                winners[j],
                r.id,
                v.winner
            );
        }
    }
    ensure!(
        winners.iter().all(Option::is_some),
        "a task without a winner: {winners:?}"
    );

    // Mid-mission the page puts every agent where its committed trajectory
    // (result file) is: the streamed plans are the committed ones.
    let trajectories: Vec<Trajectory> = results
        .iter()
        .map(|r| Trajectory::from_result(r, m.scenario.agents[r.id].start))
        .collect();
    let end = trajectories
        .iter()
        .map(Trajectory::t_end)
        .fold(1.0, f64::max);
    for t in [0.0, end * 0.4, end * 0.8] {
        b.eval(&format!("live.setTime({t}); live.frame()"))?;
        let at: Vec<[f64; 3]> = serde_json::from_value(b.eval(&format!(
            "Array.from({{ length: {n} }}, (_, i) => live.position(i))"
        ))?)?;
        for (i, tr) in trajectories.iter().enumerate() {
            let want = tr.position_at(t);
            let off = (0..3)
                .map(|k| (at[i][k] - want[k]).powi(2))
                .sum::<f64>()
                .sqrt();
            ensure!(
                off < 0.05,
                "agent {i} at t = {t:.1}: page {:?}, committed {want:?}",
                at[i]
            );
        }
    }

    // The picture for the docs, in 3D; then the pixels, in the top view
    // (where no building hides a task): at t = 0.4 of the way each agent's
    // marker in its colour, each task in its winner's colour (the nearest of
    // the palette: the no-fly zone's translucent red over the intersection
    // tints them).
    b.eval(&format!("live.setTime({}); live.frame()", end * 0.4))?;
    std::fs::write(m.out.join("live-paper-exp2.png"), &b.screenshot()?.png)?;
    b.eval(
        "const v = document.getElementById('view'); v.value = 'top'; \
         v.dispatchEvent(new Event('change')); live.frame()",
    )?;
    let shot = b.screenshot()?;
    std::fs::write(m.out.join("live-paper-exp2-top.png"), &shot.png)?;
    let colours: Vec<[u8; 3]> = (0..n).map(|i| hex(&viewer::agent_colour(i))).collect();
    let agents_px = projected(
        &mut b,
        &format!("Array.from({{ length: {n} }}, (_, i) => live.project(i))"),
    )?;
    let rect = canvas(&mut b)?;
    let mut checked = 0;
    for (i, p) in agents_px.iter().enumerate() {
        let Some(p) = *p else { continue };
        let crowded = agents_px.iter().enumerate().any(|(k, q)| {
            k != i && q.is_some_and(|q| (q[0] - p[0]).hypot(q[1] - p[1]) < MARKER_PX)
        });
        if crowded || !inside(rect, p, MARKER_PX) {
            continue;
        }
        let got = shot.pixel(p[0] as usize, p[1] as usize);
        ensure!(
            dist2(got, colours[i]) <= 3 * 8 * 8,
            "agent {i} at {p:?} shows {got:?}, not {:?}",
            colours[i]
        );
        checked += 1;
    }
    ensure!(checked > 0, "no agent marker could be checked");
    let tasks_px = projected(
        &mut b,
        &format!(
            "Array.from({{ length: {} }}, (_, j) => live.projectTask(j))",
            m.scenario.tasks.len()
        ),
    )?;
    // The palette a task pixel is judged against: every agent, nobody
    // (black), and what is around it (background, ground, building).
    let mut palette = colours.clone();
    palette.extend([
        [0, 0, 0],
        [255, 255, 255],
        [0xee, 0xf0, 0xea],
        [0xa0, 0xa0, 0xa0],
    ]);
    let mut tasks_checked = 0;
    for (j, p) in tasks_px.iter().enumerate() {
        let Some(p) = *p else { continue };
        let covered = agents_px
            .iter()
            .flatten()
            .any(|q| (q[0] - p[0]).hypot(q[1] - p[1]) < MARKER_PX)
            || tasks_px.iter().enumerate().any(|(k, q)| {
                k != j && q.is_some_and(|q| (q[0] - p[0]).hypot(q[1] - p[1]) < 2.0 * TASK_PX)
            });
        if covered || !inside(rect, p, TASK_PX) {
            continue;
        }
        let w = winners[j].context("winner")?;
        let (k, got) = nearest(&shot, p, &palette);
        ensure!(
            k == w,
            "task {} at {p:?} shows {got:?}, nearest to palette entry {k}, not its winner {w}",
            m.scenario.tasks[j].name
        );
        tasks_checked += 1;
    }
    ensure!(
        tasks_checked >= 3,
        "only {tasks_checked} tasks could be checked"
    );

    let errors = b.errors();
    ensure!(errors.is_empty(), "console errors:\n{}", errors.join("\n"));
    eprintln!(
        "viewer: live page ready after {:.2} s; every agent heard and agreed {:.1} s after launch; \
         {} messages; {checked} markers and {tasks_checked} tasks checked; screenshot {}",
        first.as_secs_f64(),
        heard.as_secs_f64(),
        snap.messages,
        m.out.join("live-paper-exp2.png").display()
    );
    drop(b);
    drop(server);
    Ok(())
}

/// `/state` and the page over plain HTTP, a 404, and a port already taken
/// (exit code 1's error, naming the port), without a mission.
#[test]
fn live_server_answers_http_and_refuses_a_taken_port() -> Result<()> {
    use std::io::{Read, Write};
    let cfg = config("paper-exp2.toml");
    let dir = coordinator_free_tests::temp_dir("viewer-live-http")?;
    let scenario = scenario::Scenario::load(&cfg)?;
    agent::write_mission_keys(&scenario, &dir)?;
    let opts = viewer::LiveOptions {
        config: cfg.clone(),
        keys: Some(dir.clone()),
        listen: Vec::new(),
        // Nobody listens there: the session opens anyway and retries.
        connect: vec![format!(
            "tls/127.0.0.1:{}",
            coordinator_free_tests::free_ports(1)?[0]
        )],
        port: 0,
    };
    let server = viewer::LiveServer::start(&opts)?;
    let get = |path: &str| -> Result<String> {
        let mut s = std::net::TcpStream::connect(server.addr())?;
        s.set_read_timeout(Some(Duration::from_secs(10)))?;
        write!(s, "GET {path} HTTP/1.1\r\nHost: x\r\n\r\n")?;
        let mut out = String::new();
        s.read_to_string(&mut out)?;
        Ok(out)
    };
    let state = get("/state")?;
    ensure!(state.starts_with("HTTP/1.1 200 OK"), "{state}");
    let body = state.split("\r\n\r\n").nth(1).context("body")?;
    let v: Value = serde_json::from_str(body)?;
    ensure!(v["mission"] == "paper-exp2" && v["messages"] == 0, "{v}");
    ensure!(v["agents"].as_array().map(Vec::len) == Some(3), "{v}");
    let page = get("/")?;
    ensure!(
        page.contains("id=\"live-config\">{\"events\":\"/events\"}"),
        "not the live page"
    );
    ensure!(get("/nope")?.starts_with("HTTP/1.1 404"));

    let taken = viewer::LiveServer::start(&viewer::LiveOptions {
        port: server.addr().port(),
        ..opts.clone()
    });
    let err = taken.err().context("a second server on the same port")?;
    ensure!(
        !err.is_usage() && err.to_string().contains(&server.addr().port().to_string()),
        "{err}"
    );

    // Keys of another mission are refused before anything opens (exit 2).
    let other = coordinator_free_tests::temp_dir("viewer-live-other-keys")?;
    agent::write_mission_keys(
        &scenario::Scenario::load(config("paper-exp1.toml"))?,
        &other,
    )?;
    let err = viewer::LiveServer::start(&viewer::LiveOptions {
        keys: Some(other),
        ..opts
    })
    .err()
    .context("keys of another mission")?;
    ensure!(
        err.is_usage() && err.to_string().contains("observer.pem"),
        "{err}"
    );
    Ok(())
}
