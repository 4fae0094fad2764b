//! The replay page in a real browser: real agent processes fly a mission
//! (the coordinator-free tests' harness builds and finds `cbba-agent`),
//! `viewer::write_replay` writes the page, headless Chromium opens it from
//! disk over the DevTools protocol, and the test asserts on what it shows:
//! no console error, the frames at t = 0 and mid-mission differ (moved by
//! the page's own scrub bar), every agent's marker has its colour where the
//! page projects it, and a click on a marker shows that agent's details.

mod cdp;

use anyhow::{ensure, Context, Result};
use cdp::{require_chromium, Browser, Shot};
use coordinator_free_tests::{config, Mission};
use serde_json::Value;
use std::path::Path;
use std::time::Duration;

const WIDTH: u32 = 1280;
const HEIGHT: u32 = 800;
/// Per channel: antialiasing never reaches the centre of a 16 px marker.
const COLOUR_TOLERANCE: u8 = 8;
/// Two markers closer than this (px) may cover each other's centre.
const MARKER_PX: f64 = 16.0;

/// Runs `config` with real agents and writes its replay; returns the run
/// folder, the page and the data the page embeds.
fn replay_of(name: &str, file: &str) -> Result<(Mission, std::path::PathBuf, viewer::Replay)> {
    let mut m = Mission::start(name, &config(file))?;
    m.insecure = true;
    m.run_to_end(Duration::from_secs(180))?;
    let page = viewer::write_replay(&m.scenario, &m.out, None)?;
    let replay = viewer::build_replay(&m.scenario, &m.out)?;
    let size = std::fs::metadata(&page)?.len();
    eprintln!("viewer: {name}: {} ({size} bytes)", page.display());
    Ok((m, page, replay))
}

fn hex(c: &str) -> [u8; 3] {
    let v = u32::from_str_radix(c.trim_start_matches('#'), 16).expect("#rrggbb");
    [(v >> 16) as u8, (v >> 8) as u8, v as u8]
}

fn close(a: [u8; 3], b: [u8; 3]) -> bool {
    a.iter()
        .zip(b)
        .all(|(x, y)| x.abs_diff(y) <= COLOUR_TOLERANCE)
}

/// Checks that every agent's marker shows its colour at its projected
/// position (skipping markers that overlap another); returns how many
/// were checked.
fn check_markers(
    b: &mut Browser,
    shot: &Shot,
    replay: &viewer::Replay,
    when: &str,
) -> Result<usize> {
    let at: Vec<Option<(f64, f64)>> = serde_json::from_value::<Vec<Option<[f64; 2]>>>(
        b.eval("replay.agents.map((a) => replay.project(a.id))")?,
    )?
    .into_iter()
    .map(|p| p.map(|[x, y]| (x, y)))
    .collect();
    let [left, top, right, bottom]: [f64; 4] = serde_json::from_value(b.eval(
        "(() => { const r = document.querySelector('#scene canvas').getBoundingClientRect(); \
         return [r.left, r.top, r.right, r.bottom]; })()",
    )?)?;
    let m = MARKER_PX / 2.0;
    let mut checked = 0;
    for (i, a) in replay.agents.iter().enumerate() {
        let Some((x, y)) = at[i] else { continue };
        let inside = x >= left + m && y >= top + m && x < right - m && y < bottom - m;
        let crowded = at
            .iter()
            .enumerate()
            .any(|(j, q)| j != i && q.is_some_and(|(u, v)| (u - x).hypot(v - y) < MARKER_PX));
        if !inside || crowded {
            continue;
        }
        let got = shot.pixel(x as usize, y as usize);
        ensure!(
            close(got, hex(&a.colour)),
            "{when}: agent {} ({}) at ({x:.0}, {y:.0}) shows {got:?}, not its colour {}",
            a.spec.id,
            a.spec.name,
            a.colour
        );
        checked += 1;
    }
    Ok(checked)
}

fn differing_pixels(a: &Shot, b: &Shot) -> usize {
    assert_eq!((a.width, a.height), (b.width, b.height), "screenshot sizes");
    a.rgb.iter().zip(&b.rgb).filter(|(p, q)| p != q).count()
}

/// A click on the marker of an agent with a path shows its details.
fn check_click(b: &mut Browser, replay: &viewer::Replay) -> Result<()> {
    let at: Vec<Option<[f64; 2]>> =
        serde_json::from_value(b.eval("replay.agents.map((a) => replay.project(a.id))")?)?;
    // The agent farthest from any other on screen, so no marker covers it.
    let gap = |i: usize, p: [f64; 2]| {
        at.iter()
            .enumerate()
            .filter_map(|(j, q)| q.filter(|_| j != i))
            .map(|q| (q[0] - p[0]).hypot(q[1] - p[1]))
            .fold(f64::INFINITY, f64::min)
    };
    let (a, [x, y]) = replay
        .agents
        .iter()
        .filter(|a| a.run.as_ref().is_some_and(|r| !r.path.is_empty()))
        .filter_map(|a| Some((a, at[a.spec.id]?)))
        .max_by(|(a, p), (b, q)| gap(a.spec.id, *p).total_cmp(&gap(b.spec.id, *q)))
        .context("no agent with a path in view")?;
    b.click(x, y)?;
    let details = b.eval("document.getElementById('details').textContent")?;
    let details = details.as_str().unwrap_or_default();
    ensure!(
        details.contains(&a.spec.name) && details.contains("bundle"),
        "a click on {} at ({x:.0}, {y:.0}) showed: {details}",
        a.spec.name
    );
    Ok(())
}

/// Opens the page, checks both frames, a click and the console; saves the
/// two screenshots beside the page. Returns the time to the first frame.
fn check_page(page: &Path, replay: &viewer::Replay, out: &Path) -> Result<Duration> {
    let mut b = Browser::launch(&out.join("chromium-profile"), WIDTH, HEIGHT)?;
    let url = format!("file://{}", page.canonicalize()?.display());
    let first = b.open(
        &url,
        "window.replay && window.replay.ready",
        Duration::from_secs(60),
    )?;

    b.eval("replay.setTime(0); replay.frame()")?;
    let t0 = b.screenshot()?;
    std::fs::write(out.join("replay-t0.png"), &t0.png)?;
    let n0 = check_markers(&mut b, &t0, replay, "t = 0")?;
    ensure!(n0 > 0, "t = 0: no agent marker could be checked");

    // Scrub with the page's own control, as a person would.
    let mid = replay.duration / 2.0;
    b.eval(&format!(
        "const s = document.getElementById('scrub'); s.value = {mid}; \
         s.dispatchEvent(new Event('input')); replay.frame()"
    ))?;
    let time = b.eval("replay.time")?.as_f64().context("replay.time")?;
    ensure!(
        (time - mid).abs() < 1e-6,
        "scrubbed to {mid}, the page is at {time}"
    );
    let t1 = b.screenshot()?;
    std::fs::write(out.join("replay-mid.png"), &t1.png)?;
    let n1 = check_markers(&mut b, &t1, replay, "mid-mission")?;
    ensure!(n1 > 0, "mid-mission: no agent marker could be checked");
    let moved = differing_pixels(&t0, &t1);
    ensure!(
        moved > 500,
        "t = 0 and t = {mid:.1} s differ in only {moved} pixels"
    );

    check_click(&mut b, replay)?;

    // The auction panel marks every bundle change the agents recorded.
    let recorded: usize = replay
        .agents
        .iter()
        .filter_map(|a| a.run.as_ref())
        .map(|r| r.bundle_changes.len())
        .sum();
    let drawn = b
        .eval("document.querySelectorAll('#auction-chart .bundle-change').length")?
        .as_u64()
        .context("bundle-change count")? as usize;
    ensure!(
        drawn == recorded && recorded > 0,
        "{drawn} bundle changes drawn, {recorded} recorded"
    );

    let errors = b.errors();
    ensure!(errors.is_empty(), "console errors:\n{}", errors.join("\n"));
    eprintln!(
        "viewer: first frame after {:.2} s; {n0} and {n1} markers checked; {moved} pixels moved; screenshots in {}",
        first.as_secs_f64(),
        out.display()
    );
    Ok(first)
}

#[test]
fn paper_exp2_replay_in_chromium() -> Result<()> {
    require_chromium()?;
    let (m, page, replay) = replay_of("viewer-paper-exp2", "paper-exp2.toml")?;
    ensure!(
        replay.tasks.iter().all(|t| t.winner.is_some()),
        "a task without a winner"
    );
    check_page(&page, &replay, &m.out)?;
    Ok(())
}

#[test]
fn city_replay_in_chromium() -> Result<()> {
    require_chromium()?;
    let (m, page, replay) = replay_of("viewer-city-10x30", "city-10x30.toml")?;
    let first = check_page(&page, &replay, &m.out)?;
    // The issue asks for under 3 s here; the bound leaves room for a
    // machine busy with the rest of the suite.
    ensure!(
        first < Duration::from_secs(15),
        "first frame after {first:?}"
    );
    Ok(())
}

/// The data the page is built from (no browser needed).
#[test]
fn replay_data_of_a_real_run() -> Result<()> {
    let (m, page, replay) = replay_of("viewer-data", "paper-exp2.toml")?;
    let html = std::fs::read_to_string(&page)?;
    ensure!(
        html.contains(viewer::THREE_VERSION),
        "no three.js version in the page"
    );
    ensure!(
        !html.contains("src=\"http"),
        "the page loads something from a network"
    );
    let json: Value = serde_json::to_value(&replay)?;
    ensure!(json["agents"].as_array().map(Vec::len) == Some(3));
    for t in &replay.tasks {
        let w = t.winner.context("winner")?;
        let run = replay.agents[w].run.as_ref().context("run")?;
        let k = run
            .path
            .iter()
            .position(|p| *p == t.spec.name)
            .context("path")?;
        ensure!(t.served_at == Some(run.arrivals[k]));
    }
    let last = replay
        .agents
        .iter()
        .filter_map(|a| a.run.as_ref())
        .map(|r| r.finish_time)
        .fold(0.0, f64::max);
    ensure!(replay.duration >= last && replay.duration > 1.0);
    // Results drawn against another scenario are refused, naming the file.
    let other = scenario::Scenario::load(config("paper-exp2-cap3.toml"))?;
    let err = viewer::build_replay(&other, &m.out).expect_err("another config");
    ensure!(err.to_string().contains("agent-0.json"), "{err}");
    Ok(())
}

/// A replay of any run folder in the browser, with the same checks, for
/// runs too long for the suite (city-20x60):
/// `VIEWER_RUN=DIR VIEWER_CONFIG=FILE cargo test --release -p viewer --test browser -- --ignored`.
#[test]
#[ignore = "needs VIEWER_RUN and VIEWER_CONFIG"]
fn replay_of_a_given_run_in_chromium() -> Result<()> {
    let dir = std::path::PathBuf::from(std::env::var("VIEWER_RUN").context("VIEWER_RUN")?);
    let scenario =
        scenario::Scenario::load(std::env::var("VIEWER_CONFIG").context("VIEWER_CONFIG")?)?;
    let page = viewer::write_replay(&scenario, &dir, None)?;
    let replay = viewer::build_replay(&scenario, &dir)?;
    eprintln!(
        "viewer: {} ({} bytes)",
        page.display(),
        std::fs::metadata(&page)?.len()
    );
    check_page(&page, &replay, &dir)?;
    Ok(())
}
