//! Harness for the coordinator-free tests: real `cbba-agent` processes on
//! localhost, no coordinator, no in-process shortcut.
//!
//! # Model
//!
//! A test is a *mission*: a scenario file (a fixture under `fixtures/`), N
//! agent processes, each `cbba-agent --config F --id i --keys D/keys
//! --listen tls/127.0.0.1:pᵢ --connect tls/127.0.0.1:pⱼ (j ≠ i) --out D`,
//! on ports pᵢ that were free when the test started (mTLS with fresh
//! mission keys written by [`Mission::start`]; `tcp/` and `--insecure`
//! when [`Mission::insecure`] is set), writing `D/agent-i.json`
//! ([`agent::AgentResult`]). The distributed outcome is then judged from
//! those files alone by the mission report's invariant checker
//! ([`report::check`], docs/DESIGN.md §9): agreement (equal digests and
//! equal task views z among the agents expected to agree), conflict-free
//! (each task in at most one path, and in its winner's path), capacities,
//! completeness, the verifier and bid arrival = committed arrival. Every
//! result read through [`Mission::results`] must also show a live loop:
//! at most 2 × `heartbeat_ms` between two of the agent's publications.
//! Facts during a run come from the wire ([`Observer`], presenting the
//! mission's read-only `observer` certificate), never from logs.
//!
//! # Getting the binary
//!
//! [`agent_binary`] asks cargo once per test process for the build of
//! `cargo test --workspace --release --no-run`, with the environment of the
//! user's shell (module `build`: why, and what cargo adds that is taken off),
//! so this suite, the README's test command and `scripts/run-mission.sh`
//! share one build and the nested cargo compiles nothing after the first.
//! `CBBA_AGENT_BIN=/path` skips cargo.
//!
//! # The suite (`tests/missions.rs`, fixtures in `fixtures/`)
//!
//! Paper experiments 1 and 2 (ST-GCS bids), ring/line/star/range topologies
//! of five agents, netem loss, delay with jitter, duplication and
//! Gilbert-Elliott bursts, a partition that heals and one that never does
//! (status `split`), SIGKILL mid-auction with and without a restart, a late
//! joiner, a rogue zenoh publisher, forged messages, a flood of oversized
//! payloads, an agent SIGSTOPped past the zenoh lease, duplicate ids,
//! another mission's config, determinism, bad configs and arguments (exit 2,
//! message naming the field), and a generated city whose first bundles
//! take seconds (`--split-after`, `--timeout` and SIGTERM mid-solve).
//!
//! # No hangs, no orphans
//!
//! Every wait in the harness has a deadline; agents also get `--timeout`.
//! Children are killed (SIGKILL) and reaped when their [`AgentProcess`] is
//! dropped, so a failing assertion leaves no process behind. Missions take
//! a slot of a process-wide semaphore ([`Mission::start`]) so that at most
//! [`parallel_missions`] run at once (`CFST_PARALLEL`, default 2): on a
//! 2-core machine many concurrent agent processes starve each other's
//! timers (heartbeats, quiet periods, split detection).

mod build;
mod check;
mod observer;
mod rogue;

pub use build::{
    agent_binary, cargo_command, run_cargo, shell_env, CargoRun, WORKSPACE_TEST_BUILD,
};
pub use check::*;
pub use observer::Observer;
pub use rogue::{Credentials, RoguePublisher};

use agent::AgentResult;
use scenario::Scenario;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::{Condvar, Mutex};
use std::time::{Duration, Instant};

/// Errors of the harness (anything that stops a test before its checks).
#[derive(Debug, thiserror::Error)]
pub enum HarnessError {
    #[error("building cbba-agent failed: {0}")]
    Build(String),
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: not an AgentResult: {message}", path.display())]
    Result { path: PathBuf, message: String },
    #[error("scenario: {0}")]
    Scenario(#[from] scenario::ScenarioError),
    #[error("agent {id} was still running {secs:.1} s after it started (killed)")]
    Hang { id: usize, secs: f64 },
    #[error("no free port: {0}")]
    Port(String),
    /// The observer's or the rogue publisher's own runtime.
    #[error("tokio: {0}")]
    Runtime(std::io::Error),
    #[error("zenoh: {0}")]
    Zenoh(String),
    #[error("{0} timed out")]
    Timeout(&'static str),
    /// Writing the mission's keys.
    #[error("keys: {0}")]
    Keys(String),
}

/// `Result` with [`HarnessError`].
pub type Result<T, E = HarnessError> = std::result::Result<T, E>;

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> HarnessError + '_ {
    move |source| HarnessError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// The workspace root (parent of this crate).
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from(".."))
}

/// A fixture file of this crate.
pub fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures")
        .join(name)
}

/// A scenario of the workspace's `configs/`.
pub fn config(name: &str) -> PathBuf {
    workspace_root().join("configs").join(name)
}

/// The cargo target dir (`CARGO_TARGET_DIR`, relative to the workspace, or
/// `<workspace>/target`).
pub fn target_dir() -> PathBuf {
    let root = workspace_root();
    std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .map(|t| if t.is_relative() { root.join(t) } else { t })
        .unwrap_or_else(|| root.join("target"))
}

/// `n` listen ports below the ephemeral range: the workspace's one
/// finder, [`cbba_results::free_ports`].
pub fn free_ports(n: usize) -> Result<Vec<u16>> {
    cbba_results::free_ports(n).map_err(|e| HarnessError::Port(e.to_string()))
}

/// A fresh, empty folder for one test, under `<target>/tmp/cfst/` (kept
/// after the run; folders older than an hour are pruned).
/// Names are unique per process.
pub fn temp_dir(test: &str) -> Result<PathBuf> {
    static SEQ: Mutex<u64> = Mutex::new(0);
    let seq = {
        let mut s = SEQ.lock().unwrap_or_else(|e| e.into_inner());
        *s += 1;
        *s
    };
    let root = target_dir().join("tmp").join("cfst");
    if seq == 1 {
        prune_old(&root, Duration::from_secs(3600));
    }
    let dir = root.join(format!("{test}-{}-{seq}", std::process::id()));
    if dir.exists() {
        std::fs::remove_dir_all(&dir).map_err(io(&dir))?;
    }
    std::fs::create_dir_all(&dir).map_err(io(&dir))?;
    Ok(dir)
}

/// Removes test folders older than `age` (folders are kept after a run
/// for post-mortems; this bounds how many pile up).
fn prune_old(root: &Path, age: Duration) {
    let Ok(entries) = std::fs::read_dir(root) else {
        return;
    };
    for e in entries.flatten() {
        let old = e
            .metadata()
            .and_then(|m| m.modified())
            .ok()
            .and_then(|t| t.elapsed().ok())
            .is_some_and(|a| a > age);
        if old {
            let _ = std::fs::remove_dir_all(e.path());
        }
    }
}

/// How many missions may run at once in this process (`CFST_PARALLEL`, default 2).
pub fn parallel_missions() -> usize {
    std::env::var("CFST_PARALLEL")
        .ok()
        .and_then(|v| v.parse().ok())
        .filter(|&n| n > 0)
        .unwrap_or(2)
}

struct Slots {
    used: Mutex<usize>,
    freed: Condvar,
}

static SLOTS: Slots = Slots {
    used: Mutex::new(0),
    freed: Condvar::new(),
};

/// A held slot of the mission semaphore; released on drop.
pub struct Slot(());

impl Slot {
    /// Waits for a free slot.
    pub fn acquire() -> Slot {
        let mut used = SLOTS.used.lock().unwrap_or_else(|e| e.into_inner());
        while *used >= parallel_missions() {
            used = SLOTS.freed.wait(used).unwrap_or_else(|e| e.into_inner());
        }
        *used += 1;
        Slot(())
    }
}

impl Drop for Slot {
    fn drop(&mut self) {
        let mut used = SLOTS.used.lock().unwrap_or_else(|e| e.into_inner());
        *used -= 1;
        SLOTS.freed.notify_one();
    }
}

/// One running agent; killed and reaped on drop.
pub struct AgentProcess {
    pub id: usize,
    child: Child,
    status: Option<ExitStatus>,
    stderr: PathBuf,
    spawned: Instant,
}

impl AgentProcess {
    /// Polls for exit until `deadline`; kills the process and errs after.
    pub fn wait_until(&mut self, deadline: Instant) -> Result<ExitStatus> {
        if let Some(s) = self.status {
            return Ok(s);
        }
        loop {
            match self.child.try_wait() {
                Ok(Some(s)) => {
                    self.status = Some(s);
                    return Ok(s);
                }
                Ok(None) => {}
                Err(e) => {
                    return Err(HarnessError::Io {
                        path: PathBuf::from(format!("pid {}", self.child.id())),
                        source: e,
                    })
                }
            }
            if Instant::now() >= deadline {
                self.kill();
                return Err(HarnessError::Hang {
                    id: self.id,
                    secs: self.spawned.elapsed().as_secs_f64(),
                });
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// SIGKILL and reap (no-op when it already exited).
    pub fn kill(&mut self) {
        if self.status.is_none() {
            let _ = self.child.kill();
            self.status = self.child.wait().ok();
        }
    }

    /// Whether it is still running.
    pub fn running(&mut self) -> bool {
        self.status.is_none() && matches!(self.child.try_wait(), Ok(None))
    }

    /// Its OS process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// What it printed on stderr so far.
    pub fn stderr(&self) -> String {
        std::fs::read_to_string(&self.stderr).unwrap_or_default()
    }
}

impl Drop for AgentProcess {
    fn drop(&mut self) {
        self.kill();
    }
}

/// What one finished agent process gave.
#[derive(Debug)]
pub struct Exit {
    pub id: usize,
    /// Exit code (`None`: killed by a signal).
    pub code: Option<i32>,
    pub stderr: String,
}

/// Runs `cbba-agent` with `args` to completion (bounded by `limit`), for
/// argument/config tests. Returns (exit code, stderr).
pub fn run_agent_args(args: &[&str], limit: Duration) -> Result<(Option<i32>, String)> {
    let bin = agent_binary()?;
    let dir = temp_dir("args")?;
    let err = dir.join("stderr");
    let file = std::fs::File::create(&err).map_err(io(&err))?;
    let child = Command::new(bin)
        .args(args)
        .current_dir(&dir)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(file)
        .spawn()
        .map_err(io(Path::new("cbba-agent")))?;
    let mut p = AgentProcess {
        id: usize::MAX,
        child,
        status: None,
        stderr: err,
        spawned: Instant::now(),
    };
    let status = p.wait_until(Instant::now() + limit)?;
    Ok((status.code(), p.stderr()))
}

/// A mission: one scenario, its agents' ports, processes and output folder.
pub struct Mission {
    pub name: String,
    pub config: PathBuf,
    pub scenario: Scenario,
    pub ports: Vec<u16>,
    pub out: PathBuf,
    /// Per-agent `--timeout` (s) given to every agent.
    pub agent_timeout: f64,
    /// Extra arguments for every agent (e.g. `--netem`, `--split-after`).
    pub extra_args: Vec<String>,
    /// Environment for the agents (`RUST_LOG`, default `info,zenoh=warn`).
    pub rust_log: String,
    /// Plain TCP (`--insecure`) instead of mTLS with [`Mission::keys`].
    /// Default false: missions run as `scripts/run-mission.sh` does.
    pub insecure: bool,
    /// The mission's keys folder (`<out>/keys`, written by
    /// [`agent::write_mission_keys`] at start).
    pub keys: PathBuf,
    procs: Vec<Option<AgentProcess>>,
    spawns: Vec<usize>,
    started: Instant,
    _slot: Slot,
}

impl Mission {
    /// Loads `config`, picks free ports and an output folder; spawns nothing.
    /// Waits for a slot of the mission semaphore first.
    pub fn start(name: &str, config: &Path) -> Result<Mission> {
        agent_binary()?; // build before taking a slot
        let slot = Slot::acquire();
        let scenario = Scenario::load(config)?;
        let n = scenario.agents.len();
        let out = temp_dir(name)?;
        let keys = out.join("keys");
        agent::write_mission_keys(&scenario, &keys)
            .map_err(|e| HarnessError::Keys(e.to_string()))?;
        Ok(Mission {
            name: name.to_string(),
            config: config.to_path_buf(),
            ports: free_ports(n)?,
            out,
            insecure: false,
            keys,
            agent_timeout: 60.0,
            extra_args: Vec::new(),
            rust_log: "info,zenoh=warn".into(),
            procs: (0..n).map(|_| None).collect(),
            spawns: vec![0; n],
            started: Instant::now(),
            scenario,
            _slot: slot,
        })
    }

    /// Number of agents in the scenario.
    pub fn n(&self) -> usize {
        self.scenario.agents.len()
    }

    /// `tls/127.0.0.1:<port of agent i>` (`tcp/...` when insecure).
    pub fn endpoint(&self, i: usize) -> String {
        let scheme = if self.insecure { "tcp" } else { "tls" };
        format!("{scheme}/127.0.0.1:{}", self.ports[i])
    }

    /// Every agent's endpoint, by id.
    pub fn endpoints(&self) -> Vec<String> {
        (0..self.n()).map(|i| self.endpoint(i)).collect()
    }

    /// The key files of `who` in [`Mission::keys`].
    pub fn key_files(&self, who: agent::Identity) -> agent::KeyFiles {
        agent::KeyFiles::of(&self.keys, who)
    }

    /// Spawns agent `id` (connecting to every other agent's port; the
    /// topology is enforced by the agents on receive, as in the design).
    pub fn spawn(&mut self, id: usize) -> Result<()> {
        let extra = self.extra_args.clone();
        self.spawn_with(id, &extra)
    }

    /// The `cbba-agent` command line of agent `id` with `config`, writing
    /// to `out` and stderr to `err`, listening on `listen` and connecting to
    /// every agent of the mission but `id`.
    fn command(
        &self,
        config: &Path,
        id: usize,
        out: &Path,
        listen: &str,
        err: &Path,
        extra: &[String],
    ) -> Result<Command> {
        let file = std::fs::File::create(err).map_err(io(err))?;
        let mut cmd = Command::new(agent_binary()?);
        cmd.arg("--config")
            .arg(config)
            .arg("--id")
            .arg(id.to_string())
            .arg("--out")
            .arg(out)
            .arg("--listen")
            .arg(listen)
            .arg("--timeout")
            .arg(format!("{}", self.agent_timeout));
        for j in (0..self.n()).filter(|&j| j != id) {
            cmd.arg("--connect").arg(self.endpoint(j));
        }
        if self.insecure {
            cmd.arg("--insecure");
        } else {
            cmd.arg("--keys").arg(&self.keys);
        }
        cmd.args(extra)
            .env("RUST_LOG", &self.rust_log)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(file);
        Ok(cmd)
    }

    /// Spawns one more `cbba-agent` beside the mission's agents, not
    /// counted as one of them: `--id id` with `config`, its own free
    /// listen port, connecting to every agent of the mission but `id`,
    /// writing to `out` (a second process with an agent's id, an agent of
    /// another mission). Killed when the returned process is dropped.
    pub fn spawn_extra(&self, config: &Path, id: usize, out: &Path) -> Result<AgentProcess> {
        let port = free_ports(1)?[0];
        let err = self.out.join(format!("extra-{id}-{port}.stderr"));
        let scheme = if self.insecure { "tcp" } else { "tls" };
        let listen = format!("{scheme}/127.0.0.1:{port}");
        let mut cmd = self.command(config, id, out, &listen, &err, &self.extra_args)?;
        let child = cmd.spawn().map_err(io(Path::new("cbba-agent")))?;
        Ok(AgentProcess {
            id,
            child,
            status: None,
            stderr: err,
            spawned: Instant::now(),
        })
    }

    /// Spawns agent `id` with `extra` instead of [`Mission::extra_args`].
    pub fn spawn_with(&mut self, id: usize, extra: &[String]) -> Result<()> {
        self.spawns[id] += 1;
        let err = self
            .out
            .join(format!("agent-{id}.stderr.{}", self.spawns[id]));
        let mut cmd = self.command(&self.config, id, &self.out, &self.endpoint(id), &err, extra)?;
        // A previous result of this id (before a restart) must not be read as the new one.
        let res = self.out.join(format!("agent-{id}.json"));
        if self.spawns[id] > 1 && res.exists() {
            let old = self
                .out
                .join(format!("agent-{id}.json.{}", self.spawns[id] - 1));
            std::fs::rename(&res, &old).map_err(io(&res))?;
        }
        let child = cmd.spawn().map_err(io(Path::new("cbba-agent")))?;
        self.procs[id] = Some(AgentProcess {
            id,
            child,
            status: None,
            stderr: err,
            spawned: Instant::now(),
        });
        Ok(())
    }

    /// Spawns every agent.
    pub fn spawn_all(&mut self) -> Result<()> {
        for id in 0..self.n() {
            self.spawn(id)?;
        }
        Ok(())
    }

    /// SIGKILLs agent `id`.
    pub fn kill(&mut self, id: usize) {
        if let Some(p) = self.procs[id].as_mut() {
            p.kill();
        }
    }

    /// The OS process id of agent `id`'s latest spawn.
    pub fn pid(&self, id: usize) -> Option<u32> {
        self.procs[id].as_ref().map(|p| p.child.id())
    }

    /// Whether agent `id` is running.
    pub fn running(&mut self, id: usize) -> bool {
        self.procs[id].as_mut().is_some_and(|p| p.running())
    }

    /// Waits for the listed agents to exit, at most `limit` in total;
    /// kills every one still running after that and errs.
    pub fn wait(&mut self, ids: &[usize], limit: Duration) -> Result<Vec<Exit>> {
        let deadline = Instant::now() + limit;
        let mut exits = Vec::new();
        for &id in ids {
            let p = match self.procs[id].as_mut() {
                Some(p) => p,
                None => continue,
            };
            match p.wait_until(deadline) {
                Ok(s) => exits.push(Exit {
                    id,
                    code: s.code(),
                    stderr: p.stderr(),
                }),
                Err(e @ HarnessError::Hang { .. }) => {
                    for q in self.procs.iter_mut().flatten() {
                        q.kill();
                    }
                    return Err(e);
                }
                Err(e) => return Err(e),
            }
        }
        Ok(exits)
    }

    /// Waits for every spawned agent (see [`Mission::wait`]).
    pub fn wait_all(&mut self, limit: Duration) -> Result<Vec<Exit>> {
        let ids: Vec<usize> = (0..self.n()).filter(|&i| self.procs[i].is_some()).collect();
        self.wait(&ids, limit)
    }

    /// The result file of agent `id`.
    pub fn result(&self, id: usize) -> Result<AgentResult> {
        read_result(&self.out.join(format!("agent-{id}.json")))
    }

    /// The result files of `ids`; asserts that each agent's loop stayed
    /// live ([`assert_heartbeats`]).
    pub fn results(&self, ids: &[usize]) -> Result<Vec<AgentResult>> {
        let r: Vec<AgentResult> = ids.iter().map(|&i| self.result(i)).collect::<Result<_>>()?;
        assert_heartbeats(&self.scenario, &r);
        Ok(r)
    }

    /// An [`Observer`] connected to every agent's endpoint (with the
    /// read-only `observer` certificate unless the mission is insecure).
    pub fn observer(&self) -> Result<Observer> {
        let cred = if self.insecure {
            Credentials::None
        } else {
            Credentials::Identity(self.key_files(agent::Identity::Observer))
        };
        Observer::connect(&self.scenario, &self.endpoints(), &cred)
    }

    /// Sends SIGTERM to agent `id` (a graceful stop).
    pub fn terminate(&mut self, id: usize) -> Result<()> {
        self.signal(id, "TERM")
    }

    /// Sends signal `sig` (`TERM`, `STOP`, `CONT`, ...) to agent `id`.
    pub fn signal(&mut self, id: usize, sig: &str) -> Result<()> {
        let Some(pid) = self.pid(id) else {
            return Ok(());
        };
        let status = Command::new("kill")
            .arg(format!("-{sig}"))
            .arg(pid.to_string())
            .status()
            .map_err(io(Path::new("kill")))?;
        if !status.success() {
            return Err(HarnessError::Io {
                path: PathBuf::from(format!("kill -{sig} {pid}")),
                source: std::io::Error::other(format!("{status}")),
            });
        }
        Ok(())
    }

    /// Seconds since [`Mission::start`].
    pub fn elapsed_s(&self) -> f64 {
        self.started.elapsed().as_secs_f64()
    }

    /// Runs every agent to completion within `limit`; asserts exit code 0
    /// for all and returns their results (sorted by id).
    pub fn run_to_end(&mut self, limit: Duration) -> Result<Vec<AgentResult>> {
        self.spawn_all()?;
        let exits = self.wait_all(limit)?;
        for e in &exits {
            assert_eq!(
                e.code,
                Some(0),
                "{}: agent {} exited with {:?}:\n{}\n(logs in {})",
                self.name,
                e.id,
                e.code,
                e.stderr,
                self.out.display()
            );
        }
        let ids: Vec<usize> = (0..self.n()).collect();
        let r = self.results(&ids)?;
        eprintln!(
            "cfst: {}: {} agents done in {:.1} s",
            self.name,
            self.n(),
            self.elapsed_s()
        );
        Ok(r)
    }
}

/// Reads and parses one `agent-<id>.json`.
pub fn read_result(path: &Path) -> Result<AgentResult> {
    cbba_results::read_result(path).map_err(|e| HarnessError::Result {
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}

/// Resident memory of a process, from `/proc/<pid>/status`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Memory {
    /// `VmRSS`: resident now (KiB).
    pub rss_kib: u64,
    /// `VmHWM`: the largest resident size so far (KiB).
    pub hwm_kib: u64,
}

/// The memory of process `pid`; `None` once it is gone (or off Linux).
pub fn memory(pid: u32) -> Option<Memory> {
    let text = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let field = |name: &str| -> Option<u64> {
        let line = text.lines().find(|l| l.starts_with(name))?;
        line[name.len()..]
            .trim()
            .trim_end_matches("kB")
            .trim()
            .parse()
            .ok()
    };
    Some(Memory {
        rss_kib: field("VmRSS:")?,
        hwm_kib: field("VmHWM:")?,
    })
}
