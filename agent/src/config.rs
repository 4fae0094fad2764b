//! Command line → [`AgentConfig`].

use crate::{AgentError, Result};
use netem::NetemSpec;
use scenario::{NetemConfig, Scenario};
use std::path::PathBuf;
use std::str::FromStr;
use std::time::Duration;

/// `cbba-agent` command line (shared by the binary and tests).
#[derive(Debug, Clone, clap::Parser)]
#[command(
    name = "cbba-agent",
    about = "One CBBA agent with ST-GCS bids, talking to its peers over zenoh",
    version
)]
pub struct Args {
    /// Scenario file (TOML).
    #[arg(long, value_name = "FILE")]
    pub config: PathBuf,
    /// This agent's id (0-based, file order of [[agents]]).
    #[arg(long, value_name = "N")]
    pub id: usize,
    /// Output folder for agent-<id>.json and agent-<id>.log [default: out/<mission>].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Network faults applied on receive, e.g. delay=100ms,jitter=50ms,loss=0.3,dup=0.05
    /// (also reorder=P, reorder_delay=D, ge=p_gb/p_bg[/loss_bad[/loss_good]], none).
    /// Overrides the scenario's [netem] field by field; partitions stay from the file.
    #[arg(long, value_name = "SPEC")]
    pub netem: Option<String>,
    /// Zenoh endpoint to listen on [default: tcp/127.0.0.1:(base_port + id)].
    #[arg(long, value_name = "EP")]
    pub listen: Option<String>,
    /// Zenoh endpoint to connect to (repeatable) [default: every other agent's default endpoint].
    #[arg(long, value_name = "EP")]
    pub connect: Vec<String>,
    /// Give up after this many seconds without agreement (exit 3).
    #[arg(long, value_name = "SECONDS", default_value_t = 120.0)]
    pub timeout: f64,
    /// Live agents unheard (directly or by gossip) for this long are unreachable:
    /// the agent finishes with those it hears (status split).
    #[arg(long, value_name = "SECONDS", default_value_t = 8.0)]
    pub split_after: f64,
    /// After agreement, keep answering for at most this long so peers learn it.
    #[arg(long, value_name = "SECONDS", default_value_t = 2.0)]
    pub linger: f64,
    /// Threads solving candidate legs in one bundle build (1..=256). Default:
    /// the host's cores shared among the scenario's agents, at least 1.
    /// Bundles and bids do not depend on it.
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
}

/// The `--threads` default: the cores shared evenly among `agents`.
fn default_threads(agents: usize) -> usize {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    cbba::BundleSettings::threads_for(cores, agents)
}

/// Everything [`crate::run`] needs, resolved and validated.
#[derive(Debug, Clone)]
pub struct AgentConfig {
    /// The loaded scenario.
    pub scenario: Scenario,
    /// This agent's id (valid in `scenario`).
    pub id: usize,
    /// Output folder (created by `run`).
    pub out: PathBuf,
    /// Merged link model (scenario `[netem]` overridden by `--netem`).
    pub netem: NetemConfig,
    /// Zenoh listen endpoint.
    pub listen: String,
    /// Zenoh connect endpoints.
    pub connect: Vec<String>,
    /// Wall-clock budget before giving up (status timeout).
    pub timeout: Duration,
    /// Unheard-for time after which a live agent is unreachable. Default 8 s.
    pub split_after: Duration,
    /// Longest wait after agreement for peers to learn it. Default 2 s.
    pub linger: Duration,
    /// Leg-solving threads per bundle build (see `Args::threads`).
    pub threads: usize,
}

impl Args {
    /// Loads the scenario and resolves defaults; every error is one line.
    pub fn into_config(self) -> Result<AgentConfig> {
        let scenario = Scenario::load(&self.config)?;
        scenario.agent(self.id)?;
        let netem = match &self.netem {
            Some(spec) => NetemSpec::from_str(spec)?.apply(scenario.netem.as_ref())?,
            None => NetemSpec::default().apply(scenario.netem.as_ref())?,
        };
        let endpoint = |i: usize| -> Result<String> {
            let port = scenario.comms.base_port as usize + i;
            if port > u16::MAX as usize {
                return Err(AgentError::Arg {
                    flag: "--listen".into(),
                    message: format!(
                        "comms.base_port {} + agent id {i} is above 65535",
                        scenario.comms.base_port
                    ),
                });
            }
            Ok(format!("tcp/127.0.0.1:{port}"))
        };
        let listen = match self.listen {
            Some(l) => l,
            None => endpoint(self.id)?,
        };
        let connect = if self.connect.is_empty() {
            (0..scenario.agents.len())
                .filter(|&j| j != self.id)
                .map(endpoint)
                .collect::<Result<Vec<_>>>()?
        } else {
            self.connect
        };
        let secs = |flag: &str, v: f64| -> Result<Duration> {
            if v.is_finite() && v > 0.0 && v < 1e6 {
                Ok(Duration::from_secs_f64(v))
            } else {
                Err(AgentError::Arg {
                    flag: flag.into(),
                    message: format!("{v} is not a positive number of seconds"),
                })
            }
        };
        let out = self
            .out
            .unwrap_or_else(|| PathBuf::from("out").join(&scenario.mission.name));
        let config = AgentConfig {
            id: self.id,
            out,
            netem,
            listen,
            connect,
            timeout: secs("--timeout", self.timeout)?,
            split_after: secs("--split-after", self.split_after)?,
            linger: secs("--linger", self.linger)?,
            threads: self
                .threads
                .unwrap_or_else(|| default_threads(scenario.agents.len())),
            scenario,
        };
        config.validate()?;
        Ok(config)
    }
}

impl AgentConfig {
    /// A configuration with the defaults of the command line.
    pub fn new(scenario: Scenario, id: usize, out: PathBuf) -> Result<AgentConfig> {
        let args = Args {
            config: scenario.source.clone(),
            id,
            out: Some(out),
            netem: None,
            listen: None,
            connect: vec![],
            timeout: 120.0,
            split_after: 8.0,
            linger: 2.0,
            threads: None,
        };
        let mut c = AgentConfig {
            scenario,
            id,
            out: PathBuf::new(),
            netem: NetemConfig::default(),
            listen: String::new(),
            connect: vec![],
            timeout: Duration::from_secs_f64(args.timeout),
            split_after: Duration::from_secs_f64(args.split_after),
            linger: Duration::from_secs_f64(args.linger),
            threads: 1,
        };
        c.netem = NetemSpec::default().apply(c.scenario.netem.as_ref())?;
        let port = c.scenario.comms.base_port as usize;
        c.listen = format!("tcp/127.0.0.1:{}", port + id);
        c.connect = (0..c.scenario.agents.len())
            .filter(|&j| j != id)
            .map(|j| format!("tcp/127.0.0.1:{}", port + j))
            .collect();
        c.out = args.out.unwrap_or_default();
        c.validate()?;
        Ok(c)
    }

    /// Checks ids, endpoints and the netem model.
    pub fn validate(&self) -> Result<()> {
        self.scenario.agent(self.id)?;
        netem::validate(&self.netem)?;
        for (flag, ep) in std::iter::once(("--listen", &self.listen))
            .chain(self.connect.iter().map(|c| ("--connect", c)))
        {
            zenoh::config::EndPoint::from_str(ep).map_err(|e| AgentError::Arg {
                flag: flag.into(),
                message: format!(
                    "`{ep}` is not a zenoh endpoint (e.g. tcp/127.0.0.1:7447): {}",
                    crate::transport::clean(e)
                ),
            })?;
        }
        if !(1..=256).contains(&self.threads) {
            return Err(AgentError::Arg {
                flag: "--threads".into(),
                message: format!("{} is not in 1..=256", self.threads),
            });
        }
        if self.split_after.is_zero() || self.timeout.is_zero() {
            return Err(AgentError::Arg {
                flag: "--timeout/--split-after".into(),
                message: "must be positive".into(),
            });
        }
        Ok(())
    }
}
