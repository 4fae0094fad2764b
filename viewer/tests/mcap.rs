//! The MCAP export of a real mission, read back with the mcap crate's
//! reader: real agent processes fly paper-exp2 (the coordinator-free tests'
//! harness builds and finds `cbba-agent`), `viewer::write_mcap` writes the
//! file, and the test checks the channels and schemas of docs/mcap.md, the
//! message counts the duration and rate give, every pose against the
//! report's evaluation of the committed trajectory (within 1 mm), and time
//! order per channel. `cbba-report mcap` itself is run too, on good input
//! and bad.

use anyhow::{ensure, Context, Result};
use cbba_results::AgentResult;
use coordinator_free_tests::{agent_binary, config, temp_dir, Mission};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;
use viewer::McapSettings;

/// Within this of the trajectory (m), as the issue asks.
const POSE_TOLERANCE_M: f64 = 1e-3;

/// One channel as read back: its schema and its messages in file order.
struct Topic {
    schema: String,
    schema_encoding: String,
    message_encoding: String,
    /// (log time, message JSON).
    messages: Vec<(u64, Value)>,
}

fn read_back(path: &Path) -> Result<BTreeMap<String, Topic>> {
    let bytes = std::fs::read(path)?;
    let summary = mcap::Summary::read(&bytes)?.context("no summary section")?;
    let mut topics: BTreeMap<String, Topic> = summary
        .channels
        .values()
        .map(|c| {
            let schema = c.schema.as_ref().expect("every channel has a schema");
            let text: Value = serde_json::from_slice(&schema.data).expect("schema is JSON");
            assert_eq!(
                text["title"],
                Value::from(schema.name.clone()),
                "{}",
                c.topic
            );
            let topic = Topic {
                schema: schema.name.clone(),
                schema_encoding: schema.encoding.clone(),
                message_encoding: c.message_encoding.clone(),
                messages: Vec::new(),
            };
            (c.topic.clone(), topic)
        })
        .collect();
    for m in mcap::MessageStream::new(&bytes)? {
        let m = m?;
        let json: Value = serde_json::from_slice(&m.data)?;
        let topic = topics
            .get_mut(&m.channel.topic)
            .context("unknown channel")?;
        topic.messages.push((m.log_time, json));
    }
    ensure!(
        summary
            .metadata_indexes
            .iter()
            .any(|i| i.name == "cbba-mission"),
        "no cbba-mission metadata"
    );
    Ok(topics)
}

/// Mission time of a log time.
fn mission_time(log_time: u64) -> f64 {
    (log_time - viewer::MCAP_EPOCH_NS) as f64 / 1e9
}

fn stamp_ns(v: &Value) -> Option<u64> {
    Some(v["sec"].as_u64()? * 1_000_000_000 + v["nsec"].as_u64()?)
}

fn xyz(v: &Value) -> [f64; 3] {
    ["x", "y", "z"].map(|k| v[k].as_f64().unwrap_or(f64::NAN))
}

fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// The timeline's length as the export defines it: the latest trajectory
/// end or finish of any agent, at least 1 s.
fn duration(results: &[AgentResult], trajs: &[report::Trajectory]) -> f64 {
    trajs
        .iter()
        .map(report::Trajectory::t_end)
        .chain(results.iter().map(|r| r.finish_time))
        .fold(1.0, f64::max)
}

fn check_channels(topics: &BTreeMap<String, Topic>, m: &Mission) -> Result<()> {
    let scene = "foxglove.SceneUpdate";
    let mut want: BTreeMap<String, &str> = [
        (viewer::TOPIC_WORLD, scene),
        (viewer::TOPIC_PATHS, scene),
        (viewer::TOPIC_AGENTS, scene),
        (viewer::TOPIC_TASKS, scene),
        // paper-exp2 has moving tasks but no moving obstacles.
        (viewer::TOPIC_MOVING_TASKS, scene),
        (viewer::TOPIC_TASK_STATES, "cbba.TaskStates"),
    ]
    .into_iter()
    .map(|(t, s)| (t.to_string(), s))
    .collect();
    for a in &m.scenario.agents {
        want.insert(viewer::pose_topic(&a.name), "foxglove.FrameTransform");
    }
    let got: BTreeMap<String, &str> = topics
        .iter()
        .map(|(t, c)| (t.clone(), c.schema.as_str()))
        .collect();
    ensure!(got == want, "channels {got:?}, documented {want:?}");
    for (name, t) in topics {
        ensure!(
            t.schema_encoding == "jsonschema" && t.message_encoding == "json",
            "{name}: {} / {}",
            t.schema_encoding,
            t.message_encoding
        );
        let times: Vec<u64> = t.messages.iter().map(|(lt, _)| *lt).collect();
        ensure!(
            times.windows(2).all(|w| w[0] < w[1]),
            "{name}: log times not increasing"
        );
    }
    Ok(())
}

/// Every pose equals the trajectory's position at its time.
fn check_poses(
    topics: &BTreeMap<String, Topic>,
    m: &Mission,
    trajs: &[report::Trajectory],
    ticks: usize,
) -> Result<()> {
    for (a, traj) in m.scenario.agents.iter().zip(trajs) {
        let topic = &topics[&viewer::pose_topic(&a.name)];
        ensure!(
            topic.messages.len() == ticks,
            "{}: {} poses, want {ticks}",
            a.name,
            topic.messages.len()
        );
        let mut worst = 0.0_f64;
        for (lt, msg) in &topic.messages {
            ensure!(
                stamp_ns(&msg["timestamp"]) == Some(*lt),
                "{}: stamp",
                a.name
            );
            ensure!(msg["child_frame_id"] == viewer::agent_frame(&a.name).as_str());
            let t = mission_time(*lt);
            let err = distance(xyz(&msg["translation"]), traj.position_at(t));
            ensure!(
                err <= POSE_TOLERANCE_M,
                "{} at t = {t}: {err} m off its trajectory",
                a.name
            );
            worst = worst.max(err);
        }
        // A moment in mid-flight, named for the reader of a failure.
        let mid = &topic.messages[ticks / 2];
        eprintln!(
            "mcap: {} at t = {:.1} s: {:?} (worst error {worst:.2e} m)",
            a.name,
            mission_time(mid.0),
            xyz(&mid.1["translation"])
        );
    }
    Ok(())
}

/// The moving tasks are where they are, and the last task state has every
/// task served by the agent whose path holds it.
fn check_tasks(
    topics: &BTreeMap<String, Topic>,
    m: &Mission,
    results: &[AgentResult],
    ticks: usize,
) -> Result<()> {
    let moving = &topics[viewer::TOPIC_MOVING_TASKS].messages;
    ensure!(
        moving.len() == ticks,
        "{} moving-task updates",
        moving.len()
    );
    for (lt, msg) in moving {
        let t = mission_time(*lt);
        for e in msg["entities"].as_array().context("entities")? {
            let id = e["id"].as_str().context("id")?;
            let task = m.scenario.tasks.iter().find(|k| k.name == id);
            let task = task.context("an entity that is no task")?;
            let at = xyz(&e["spheres"][0]["pose"]["position"]);
            ensure!(distance(at, task.position_at(t)) <= POSE_TOLERANCE_M);
        }
    }
    let served: Vec<f64> = results.iter().flat_map(|r| r.arrivals.clone()).collect();
    let mut distinct: Vec<u64> = std::iter::once(0.0)
        .chain(served)
        .map(viewer::log_time)
        .collect();
    distinct.sort_unstable();
    distinct.dedup();
    let states = &topics[viewer::TOPIC_TASK_STATES].messages;
    ensure!(
        states.len() == distinct.len(),
        "{} task states",
        states.len()
    );
    ensure!(topics[viewer::TOPIC_TASKS].messages.len() == distinct.len());
    let last = &states.last().context("no task state")?.1;
    for s in last["tasks"].as_array().context("tasks")? {
        let name = s["name"].as_str().context("name")?;
        let holder = results.iter().find(|r| r.path.iter().any(|p| p == name));
        ensure!(
            s["served"] == true && s["winner"].as_u64() == holder.map(|r| r.id as u64),
            "{name}: {s}"
        );
    }
    for once in [
        viewer::TOPIC_WORLD,
        viewer::TOPIC_PATHS,
        viewer::TOPIC_AGENTS,
    ] {
        ensure!(topics[once].messages.len() == 1, "{once}: not one message");
    }
    let world = &topics[viewer::TOPIC_WORLD].messages[0].1["entities"];
    let boxes = m.scenario.world.obstacles.len() + 1;
    ensure!(
        world.as_array().map(Vec::len) == Some(boxes),
        "world: {world}"
    );
    Ok(())
}

/// `cbba-report`, built beside `cbba-agent` by the harness's workspace build.
fn report_binary() -> Result<PathBuf> {
    let bin = agent_binary()?.with_file_name("cbba-report");
    ensure!(
        bin.is_file(),
        "no {} (set by CBBA_AGENT_BIN?)",
        bin.display()
    );
    Ok(bin)
}

fn cbba_report(args: &[&str]) -> Result<(Option<i32>, String)> {
    let out = Command::new(report_binary()?).args(args).output()?;
    Ok((
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    ))
}

fn check_cli(m: &Mission) -> Result<()> {
    let dir = m.out.to_str().context("path")?;
    let cfg = m.config.to_str().context("path")?;
    let out = m.out.join("cli.mcap");
    let (code, err) = cbba_report(&[
        "mcap",
        dir,
        "--config",
        cfg,
        "--out",
        out.to_str().context("path")?,
        "--rate",
        "4",
    ])?;
    ensure!(code == Some(0), "cbba-report mcap: {code:?}: {err}");
    ensure!(read_back(&out)?.contains_key(viewer::TOPIC_WORLD));

    // Bad input: exit 2 with a message naming the file or the argument.
    let (code, err) = cbba_report(&["mcap", dir, "--config", cfg, "--rate", "0"])?;
    ensure!(code == Some(2) && err.contains("--rate"), "{code:?}: {err}");
    let other = config("paper-exp2-cap3.toml");
    let other = other.to_str().context("path")?;
    let (code, err) = cbba_report(&["mcap", dir, "--config", other])?;
    ensure!(
        code == Some(2) && err.contains("agent-0.json"),
        "{code:?}: {err}"
    );
    let bad = temp_dir("viewer-mcap-bad")?;
    std::fs::copy(m.out.join("agent-1.json"), bad.join("agent-1.json"))?;
    std::fs::write(bad.join("agent-0.json"), "{ not json")?;
    let bad_dir = bad.to_str().context("path")?;
    let (code, err) = cbba_report(&["mcap", bad_dir, "--config", cfg])?;
    ensure!(
        code == Some(2) && err.contains("agent-0.json"),
        "{code:?}: {err}"
    );
    Ok(())
}

#[test]
fn paper_exp2_mcap_reads_back() -> Result<()> {
    let mut m = Mission::start("viewer-mcap", &config("paper-exp2.toml"))?;
    m.insecure = true;
    let results = m.run_to_end(Duration::from_secs(180))?;
    let settings = McapSettings::default();
    let path = viewer::write_mcap(&m.scenario, &m.out, None, &settings)?;
    eprintln!(
        "mcap: {} ({} bytes)",
        path.display(),
        std::fs::metadata(&path)?.len()
    );
    let topics = read_back(&path)?;
    let trajs: Vec<report::Trajectory> = results
        .iter()
        .map(|r| report::Trajectory::from_result(r, m.scenario.agents[r.id].start))
        .collect();
    let ticks = (duration(&results, &trajs) * settings.rate_hz - 1e-9).ceil() as usize + 1;
    check_channels(&topics, &m)?;
    check_poses(&topics, &m, &trajs, ticks)?;
    check_tasks(&topics, &m, &results, ticks)?;
    check_cli(&m)?;
    Ok(())
}

/// The export of any run folder, read back with the same checks of
/// channels and time order, for runs too long for the suite (city-20x60):
/// `VIEWER_RUN=DIR VIEWER_CONFIG=FILE cargo test --release -p viewer --test mcap -- --ignored`.
#[test]
#[ignore = "needs VIEWER_RUN and VIEWER_CONFIG"]
fn mcap_of_a_given_run() -> Result<()> {
    let dir = PathBuf::from(std::env::var("VIEWER_RUN").context("VIEWER_RUN")?);
    let scenario =
        scenario::Scenario::load(std::env::var("VIEWER_CONFIG").context("VIEWER_CONFIG")?)?;
    let path = viewer::write_mcap(&scenario, &dir, None, &McapSettings::default())?;
    let topics = read_back(&path)?;
    let messages: usize = topics.values().map(|t| t.messages.len()).sum();
    eprintln!(
        "mcap: {} ({} bytes, {} channels, {messages} messages)",
        path.display(),
        std::fs::metadata(&path)?.len(),
        topics.len()
    );
    for (name, t) in &topics {
        let times: Vec<u64> = t.messages.iter().map(|(lt, _)| *lt).collect();
        ensure!(
            times.windows(2).all(|w| w[0] < w[1]),
            "{name}: not in time order"
        );
    }
    Ok(())
}
