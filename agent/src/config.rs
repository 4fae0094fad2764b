//! Command line → [`AgentConfig`].

use crate::keys::{Identity, KeyFiles};
use crate::{AgentError, Result, TransportKind};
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
    version,
    after_help = "Keys: `cbba-agent keys --config FILE --out DIR` writes the mission's CA and \
                  every agent's certificate (see `cbba-agent keys --help`)."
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
    /// The mission's keys folder (written by `cbba-agent keys`): mTLS with
    /// this agent's certificate `agent-<id>.pem` and zenoh access control.
    /// Required unless --insecure.
    #[arg(long, value_name = "DIR", conflicts_with = "insecure")]
    pub keys: Option<PathBuf>,
    /// Plain TCP without authentication: any local process can publish as
    /// any agent. Announced in the log and recorded in the result file.
    #[arg(long)]
    pub insecure: bool,
    /// Zenoh endpoint to listen on [default: tls/127.0.0.1:(base_port + id),
    /// tcp/... with --insecure].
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

/// `cbba-agent keys` command line.
#[derive(Debug, Clone, clap::Parser)]
#[command(
    name = "cbba-agent keys",
    bin_name = "cbba-agent keys",
    about = "Writes a mission's keys: ca.pem + ca.key, agent-<i>.pem + agent-<i>.key for every \
             agent, observer.pem + observer.key (private keys mode 0600). Certificates' common \
             names: cbba-<mission>-agent-<i>, cbba-<mission>-observer; SANs 127.0.0.1, localhost."
)]
pub struct KeysArgs {
    /// Scenario file (TOML): mission name and number of agents.
    #[arg(long, value_name = "FILE")]
    pub config: PathBuf,
    /// Folder to write the keys into (created; existing key files are replaced).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

impl KeysArgs {
    /// Loads the scenario and writes the keys; returns the files written.
    pub fn run(&self) -> Result<Vec<PathBuf>> {
        let scenario = Scenario::load(&self.config)?;
        crate::keys::write_mission_keys(&scenario, &self.out)
    }
}

/// How the agent talks to its peers.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Security {
    /// zenoh `tls/` links with client authentication and access control
    /// ([`crate::access_control`]), from these files.
    Tls(KeyFiles),
    /// `tcp/` links, no authentication (`--insecure`).
    Insecure,
}

impl Security {
    /// The endpoint scheme it uses.
    pub fn scheme(&self) -> &'static str {
        match self {
            Security::Tls(_) => "tls",
            Security::Insecure => "tcp",
        }
    }

    /// What the result file records.
    pub fn kind(&self) -> TransportKind {
        match self {
            Security::Tls(_) => TransportKind::Tls,
            Security::Insecure => TransportKind::TcpInsecure,
        }
    }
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
    /// TLS with which keys, or plain TCP (`--keys` / `--insecure`).
    pub security: Security,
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
        let security = match (&self.keys, self.insecure) {
            (Some(dir), _) => {
                Security::Tls(KeyFiles::load(dir, &scenario, Identity::Agent(self.id))?)
            }
            (None, true) => Security::Insecure,
            (None, false) => {
                return Err(AgentError::Arg {
                    flag: "--keys".into(),
                    message: format!(
                        "missing: agents talk over mTLS by default; write the mission's keys \
                         with `cbba-agent keys --config {} --out DIR` and pass --keys DIR \
                         (or --insecure for plain TCP without authentication)",
                        self.config.display()
                    ),
                })
            }
        };
        let scheme = security.scheme();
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
            Ok(format!("{scheme}/127.0.0.1:{port}"))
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
            security,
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
    /// A configuration with the defaults of the command line, but plain
    /// TCP ([`Security::Insecure`]: in-process use has no keys folder; set
    /// `security` and the endpoints for TLS).
    pub fn new(scenario: Scenario, id: usize, out: PathBuf) -> Result<AgentConfig> {
        let args = Args {
            config: scenario.source.clone(),
            id,
            out: Some(out),
            netem: None,
            keys: None,
            insecure: true,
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
            security: Security::Insecure,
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
            let scheme = self.security.scheme();
            let e = zenoh::config::EndPoint::from_str(ep).map_err(|e| AgentError::Arg {
                flag: flag.into(),
                message: format!(
                    "`{ep}` is not a zenoh endpoint (e.g. {scheme}/127.0.0.1:7447): {}",
                    crate::transport::clean(e)
                ),
            })?;
            if e.protocol().as_str() != scheme {
                return Err(AgentError::Arg {
                    flag: flag.into(),
                    message: match self.security {
                        Security::Tls(_) => format!(
                            "`{ep}`: with --keys every endpoint is tls/... (plain TCP needs --insecure)"
                        ),
                        Security::Insecure => {
                            format!("`{ep}`: with --insecure every endpoint is tcp/...")
                        }
                    },
                });
            }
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
