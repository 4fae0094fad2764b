//! `cbba-report`: the mission report (docs/DESIGN.md §8).
//!
//! ```text
//! cbba-report mission --config FILE --out DIR [--killed ID]... [--exit ID=CODE]...
//!                     [--netem SPEC] [--wall-time S] [--no-pictures]
//! cbba-report sweep --out DIR RUN_DIR...
//! cbba-report scale --out DIR [--title T] [--svg FILE] RUN_DIR...
//! cbba-report compare --out DIR [--title T] [LABEL=]RUN_DIR...
//! cbba-report info --config FILE [--netem SPEC]
//! cbba-report free-ports N
//! cbba-report replay DIR [--config FILE] [--out FILE]
//! cbba-report mcap DIR [--config FILE] [--out FILE] [--rate HZ]
//! cbba-report live --config FILE (--keys DIR | --insecure) [--listen EP]... [--connect EP]... [--port P]
//! ```
//!
//! Exit codes: 0 the run is ok (or the subcommand succeeded), 1 the mission
//! failed (the reason on one line), 2 bad arguments, config or files.

use clap::{Parser, Subcommand};
use report::{ReportError, RunInfo};
use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Debug, Parser)]
#[command(
    name = "cbba-report",
    version,
    about = "Merges agent results, verifies, prints and draws a mission"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Merge <out>/agent-<id>.json into <out>/summary.json, verify every
    /// trajectory, print the table and draw the SVGs. Exit 0 iff the run is ok.
    Mission {
        /// The scenario file the agents ran.
        #[arg(long, value_name = "FILE")]
        config: PathBuf,
        /// The run's output folder (holds agent-<id>.json).
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// An agent the runner SIGKILLed (repeatable).
        #[arg(long, value_name = "ID")]
        killed: Vec<usize>,
        /// An agent process's exit code, `ID=CODE` (repeatable).
        #[arg(long = "exit", value_name = "ID=CODE", value_parser = parse_exit)]
        exits: Vec<(usize, i32)>,
        /// The --netem spec the agents were given.
        #[arg(long, value_name = "SPEC")]
        netem: Option<String>,
        /// Wall time of the whole run (s) [default: the agents' longest].
        #[arg(long, value_name = "S")]
        wall_time: Option<f64>,
        /// Skip the pictures.
        #[arg(long)]
        no_pictures: bool,
    },
    /// Aggregate fault-sweep runs (folders loss<L>_delay<D>_seed<S>) into
    /// <out>/sweep.csv and <out>/sweep.svg.
    Sweep {
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// Title of the plot.
        #[arg(long, default_value = "convergence time vs loss and delay")]
        title: String,
        #[arg(required = true, value_name = "RUN_DIR")]
        runs: Vec<PathBuf>,
    },
    /// Aggregate mission runs of the scaling bench (each RUN_DIR holds a
    /// run's summary.json and optionally loadavg) into <out>/scale.csv,
    /// <out>/scale.md (the README table: medians per mission) and
    /// <out>/scale.svg; print every run and the medians. Exit 0 iff every
    /// run is ok.
    Scale {
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// Title of the plot.
        #[arg(
            long,
            default_value = "end-to-end missions, one OS process per agent (medians)"
        )]
        title: String,
        /// Write the plot here instead of <out>/scale.svg.
        #[arg(long, value_name = "FILE")]
        svg: Option<PathBuf>,
        #[arg(required = true, value_name = "RUN_DIR")]
        runs: Vec<PathBuf>,
    },
    /// Compare runs of the same worlds with different bids (what
    /// scripts/compare-bids.sh makes): each RUN_DIR holds a run's
    /// summary.json, LABEL names its world [default: the mission name].
    /// Writes <out>/compare.md, <out>/compare.csv and <out>/compare.svg
    /// (grouped bars) and prints the table. Exit 0 iff every run is ok.
    Compare {
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// Title of the plot.
        #[arg(long, default_value = "ST-GCS bids vs straight-line bids")]
        title: String,
        #[arg(required = true, value_name = "[LABEL=]RUN_DIR")]
        runs: Vec<String>,
    },
    /// Validate a scenario and print `mission=<name>`, `agents=<n>`,
    /// `tasks=<m>`, `horizon=<s>` (one per line, for scripts).
    Info {
        #[arg(long, value_name = "FILE")]
        config: PathBuf,
        /// Also check a --netem spec against the scenario's [netem].
        #[arg(long, value_name = "SPEC")]
        netem: Option<String>,
    },
    /// Print N free TCP ports on 127.0.0.1, one per line: below the
    /// ephemeral range (so no outgoing connection takes one), probed by
    /// binding all N together, then released.
    FreePorts {
        #[arg(value_name = "N")]
        n: usize,
    },
    /// Write one self-contained HTML page that replays the run in 3D with a
    /// timeline, opening without a network (docs/replay.md).
    Replay {
        #[command(flatten)]
        run: RunDir,
        /// Where to write the page [default: DIR/replay.html].
        #[arg(long, value_name = "FILE")]
        out: Option<PathBuf>,
    },
    /// Export the run as MCAP with Foxglove schemas, for Foxglove or
    /// Lichtblick (topics in docs/mcap.md).
    Mcap {
        #[command(flatten)]
        run: RunDir,
        /// Where to write the file [default: DIR/mission.mcap].
        #[arg(long, value_name = "FILE")]
        out: Option<PathBuf>,
        /// Ticks per second of mission time for poses and moving things.
        #[arg(long, value_name = "HZ", default_value_t = viewer::McapSettings::default().rate_hz)]
        rate: f64,
    },
    /// Watch a running mission: join its zenoh network as the read-only
    /// observer and serve the replay page, fed live, on
    /// http://127.0.0.1:PORT/ until interrupted (docs/replay.md, "Live view").
    Live {
        /// The scenario the agents run.
        #[arg(long, value_name = "FILE")]
        config: PathBuf,
        /// The mission's keys folder (`cbba-agent keys`): mTLS with observer.pem.
        #[arg(long, value_name = "DIR", required_unless_present = "insecure")]
        keys: Option<PathBuf>,
        /// Plain TCP, for a mission whose agents run with --insecure.
        #[arg(long, conflicts_with = "keys")]
        insecure: bool,
        /// Zenoh endpoint to listen on (repeatable) [default: none].
        #[arg(long, value_name = "EP")]
        listen: Vec<String>,
        /// Zenoh endpoint to connect to (repeatable) [default: every agent's
        /// default endpoint, tls/127.0.0.1:(base_port + id)].
        #[arg(long, value_name = "EP")]
        connect: Vec<String>,
        /// HTTP port on 127.0.0.1 (0: any free port).
        #[arg(long, value_name = "P", default_value_t = 0)]
        port: u16,
    },
}

/// A finished run's folder and the scenario it ran: what `replay` and
/// `mcap` read.
#[derive(Debug, clap::Args)]
struct RunDir {
    /// The run's output folder (holds agent-<id>.json).
    #[arg(value_name = "DIR")]
    dir: PathBuf,
    /// The scenario the agents ran [default: configs/<mission>.toml].
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
}

fn parse_exit(s: &str) -> Result<(usize, i32), String> {
    let (id, code) = s
        .split_once('=')
        .ok_or_else(|| format!("`{s}` is not ID=CODE"))?;
    Ok((
        id.trim()
            .parse()
            .map_err(|_| format!("`{id}` is not an agent id"))?,
        code.trim()
            .parse()
            .map_err(|_| format!("`{code}` is not an exit code"))?,
    ))
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("cbba-report: {e}");
            ExitCode::from(if e.is_usage() { 2 } else { 1 })
        }
    }
}

fn run(cli: Cli) -> report::Result<ExitCode> {
    match cli.command {
        Command::Mission {
            config,
            out,
            killed,
            exits,
            netem,
            wall_time,
            no_pictures,
        } => {
            let scenario = scenario::Scenario::load(&config)?;
            if !out.is_dir() {
                return Err(ReportError::Usage(format!(
                    "--out {}: no such folder (did the agents run?)",
                    out.display()
                )));
            }
            if let Some(w) = wall_time {
                if !(w.is_finite() && w >= 0.0) {
                    return Err(ReportError::Usage(format!(
                        "--wall-time {w}: not a duration"
                    )));
                }
            }
            let info = RunInfo {
                killed: killed.into_iter().collect::<BTreeSet<_>>(),
                exit_codes: exits.into_iter().collect::<BTreeMap<_, _>>(),
                wall_time_s: wall_time,
                netem_spec: netem,
            };
            let summary = report::summarize_dir(&scenario, &out, &info)?;
            let path = report::write_summary(&out, &summary)?;
            print!("{}", report::render_table(&summary));
            println!("summary: {}", path.display());
            if !no_pictures {
                let trajs = report::trajectories(&scenario, &out, &summary);
                let files = report::draw_all(&scenario, &summary, &trajs, &out)?;
                let names: Vec<String> = files
                    .iter()
                    .filter_map(|f| f.file_name().map(|n| n.to_string_lossy().into_owned()))
                    .collect();
                println!("pictures: {}/{{{}}}", out.display(), names.join(","));
            }
            Ok(match summary.reason() {
                None => ExitCode::SUCCESS,
                Some(r) => {
                    eprintln!("cbba-report: {}: FAILED: {r}", summary.mission);
                    ExitCode::from(1)
                }
            })
        }
        Command::Sweep { out, title, runs } => {
            std::fs::create_dir_all(&out).map_err(|source| ReportError::Io {
                path: out.clone(),
                source,
            })?;
            let rows = report::read_runs(&runs)?;
            let csv = out.join("sweep.csv");
            std::fs::write(&csv, report::sweep_csv(&rows)).map_err(|source| ReportError::Io {
                path: csv.clone(),
                source,
            })?;
            let svg = out.join("sweep.svg");
            report::plot_sweep(&rows, &svg, &title)?;
            print!("{}", report::render_sweep(&rows));
            println!("sweep: {} {}", csv.display(), svg.display());
            Ok(ExitCode::SUCCESS)
        }
        Command::Scale {
            out,
            title,
            svg,
            runs,
        } => {
            let io = |path: &PathBuf| {
                let path = path.clone();
                move |source| ReportError::Io { path, source }
            };
            std::fs::create_dir_all(&out).map_err(io(&out))?;
            let rows: Vec<report::ScaleRun> =
                runs.iter().map(|d| report::read_scale_run(d)).collect();
            let csv = out.join("scale.csv");
            std::fs::write(&csv, report::scale_csv(&rows)).map_err(io(&csv))?;
            let md = out.join("scale.md");
            let table = report::scale_markdown(&rows);
            std::fs::write(&md, &table).map_err(io(&md))?;
            let svg = svg.unwrap_or_else(|| out.join("scale.svg"));
            report::plot_scale(&rows, &svg, &title)?;
            print!("{}", report::render_scale(&rows));
            println!();
            print!("{table}");
            println!(
                "scale: {} {} {}",
                csv.display(),
                md.display(),
                svg.display()
            );
            let failed = rows.iter().filter(|r| !r.ok).count();
            Ok(if failed == 0 {
                ExitCode::SUCCESS
            } else {
                eprintln!("cbba-report: scale: {failed} of {} runs failed", rows.len());
                ExitCode::from(1)
            })
        }
        Command::Compare { out, title, runs } => {
            let io = |path: &PathBuf| {
                let path = path.clone();
                move |source| ReportError::Io { path, source }
            };
            std::fs::create_dir_all(&out).map_err(io(&out))?;
            let rows: Vec<report::CompareRow> =
                runs.iter().map(|d| report::read_compare_run(d)).collect();
            let csv = out.join("compare.csv");
            std::fs::write(&csv, report::compare_csv(&rows)).map_err(io(&csv))?;
            let md = out.join("compare.md");
            std::fs::write(&md, report::compare_markdown(&rows)).map_err(io(&md))?;
            let svg = out.join("compare.svg");
            report::plot_compare(&rows, &svg, &title)?;
            print!("{}", report::render_compare(&rows));
            println!(
                "compare: {} {} {}",
                md.display(),
                csv.display(),
                svg.display()
            );
            let failed = rows.iter().filter(|r| !r.ok).count();
            Ok(if failed == 0 {
                ExitCode::SUCCESS
            } else {
                eprintln!(
                    "cbba-report: compare: {failed} of {} runs failed",
                    rows.len()
                );
                ExitCode::from(1)
            })
        }
        Command::Info { config, netem } => {
            let s = scenario::Scenario::load(&config)?;
            if let Some(spec) = netem {
                netem::NetemSpec::parse(&spec)?.apply(s.netem.as_ref())?;
            }
            println!("mission={}", s.mission.name);
            println!("agents={}", s.agents.len());
            println!("tasks={}", s.tasks.len());
            println!("horizon={}", s.mission.horizon);
            Ok(ExitCode::SUCCESS)
        }
        Command::FreePorts { n } => {
            if n == 0 || n > 1000 {
                return Err(ReportError::Usage(format!(
                    "free-ports {n}: ask for 1..=1000 ports"
                )));
            }
            let ports = cbba_results::free_ports(n).map_err(|e| ReportError::Io {
                path: PathBuf::from("127.0.0.1"),
                source: std::io::Error::other(e),
            })?;
            for p in ports {
                println!("{p}");
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Replay { run, out } => Ok(viewer_outcome(
            "replay",
            viewer::replay_dir(&run.dir, run.config.as_deref(), out.as_deref()),
        )),
        Command::Live {
            config,
            keys,
            insecure: _,
            listen,
            connect,
            port,
        } => {
            let opts = viewer::LiveOptions {
                config,
                keys,
                listen,
                connect,
                port,
            };
            let served = viewer::LiveServer::start(&opts).and_then(|server| {
                println!("live: {} (Ctrl-C to stop)", server.url());
                server.run_until_signal()
            });
            Ok(match served {
                Ok(()) => ExitCode::SUCCESS,
                Err(e) => {
                    eprintln!("cbba-report: live: {e}");
                    ExitCode::from(if e.is_usage() { 2 } else { 1 })
                }
            })
        }
        Command::Mcap { run, out, rate } => {
            let settings = viewer::McapSettings { rate_hz: rate };
            Ok(viewer_outcome(
                "mcap",
                viewer::mcap_dir(&run.dir, run.config.as_deref(), out.as_deref(), &settings),
            ))
        }
    }
}

/// Prints what a viewer subcommand wrote, or its error: exit 2 for bad
/// input, 1 for a failed write.
fn viewer_outcome(what: &str, written: viewer::Result<PathBuf>) -> ExitCode {
    match written {
        Ok(path) => {
            println!("{what}: {}", path.display());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("cbba-report: {what}: {e}");
            ExitCode::from(if e.is_usage() { 2 } else { 1 })
        }
    }
}
