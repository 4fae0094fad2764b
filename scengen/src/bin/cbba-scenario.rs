//! `cbba-scenario gen --agents N --tasks M --seed S [--blocks B]
//! [--moving-obstacles K] [--vehicle-size LxWxH] [--vehicle-lifetime L]
//! [--city-size METRES] [--horizon SECONDS] [--topology T] [--base-port P] [--name NAME]
//! [--threads N] [--no-check] [--out FILE]`: writes a city scenario
//! (stdout without `--out`). Notes and timings go to stderr. Exit 0 on
//! success, 2 on a bad argument or an unwritable output, 1 on an internal
//! failure (the planner refusing the world, or a generated file that does
//! not validate).

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use clap::{Parser, Subcommand};
use scengen::{
    generate, parse_topology, parse_vehicle_lifetime, parse_vehicle_size, shell_line, Error,
    GenConfig, VehicleLifetime,
};

#[derive(Parser)]
#[command(name = "cbba-scenario", about = "Scenario tools for cbba-stgcs")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Generate a city-grid scenario; every task is checked reachable with the planner.
    Gen(GenArgs),
}

#[derive(clap::Args)]
struct GenArgs {
    /// Agents in the team.
    #[arg(long)]
    agents: usize,
    /// Tasks to draw (tasks no agent reaches are dropped, with a note).
    #[arg(long)]
    tasks: usize,
    /// Seed of every random choice (also `mission.seed`).
    #[arg(long)]
    seed: u64,
    /// City blocks, laid out in rows of ceil(sqrt(B)).
    #[arg(long, default_value_t = 36)]
    blocks: usize,
    /// Street vehicles as moving obstacles.
    #[arg(long, default_value_t = 4)]
    moving_obstacles: usize,
    /// Every vehicle's size in metres, LENGTHxWIDTHxHEIGHT (e.g. 15x12x10);
    /// default 10 x 3 m, 3-5 m tall. Taller than 5 m lifts the agents'
    /// starts and the vehicle tasks by the difference.
    #[arg(long, value_parser = parse_vehicle_size)]
    vehicle_size: Option<[f64; 3]>,
    /// pass (one pass of its street), full (the whole horizon) or
    /// SECONDS..SECONDS (drawn); full and drawn lifetimes drive slower.
    #[arg(long, default_value = "pass", value_parser = parse_vehicle_lifetime)]
    vehicle_lifetime: VehicleLifetime,
    /// The world's width in metres (default: 40 m blocks, 20 m streets);
    /// blocks and streets scale together.
    #[arg(long)]
    city_size: Option<f64>,
    /// mission.horizon in seconds (default: long enough for the fullest
    /// bundle of half-diagonal legs at the slowest speed).
    #[arg(long)]
    horizon: Option<f64>,
    /// full, ring, line, star or range:METRES (starts drawn so the
    /// agents' graph under the range is connected).
    #[arg(long, default_value = "full", value_parser = parse_topology)]
    topology: scenario::Topology,
    /// Agent i listens on tcp/127.0.0.1:(base_port + i).
    #[arg(long, default_value_t = 7800)]
    base_port: u16,
    /// mission.name (default city-<agents>x<tasks>-s<seed>).
    #[arg(long)]
    name: Option<String>,
    /// Threads for the reachability check (the output does not depend on it).
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// Skip the planner reachability check (the header says so).
    #[arg(long)]
    no_check: bool,
    /// Output file (default: stdout).
    #[arg(long)]
    out: Option<PathBuf>,
}

fn main() -> ExitCode {
    // clap exits 2 on a usage error, 0 for --help.
    let Cmd::Gen(a) = Cli::try_parse().unwrap_or_else(|e| e.exit()).cmd;
    let cfg = GenConfig {
        agents: a.agents,
        tasks: a.tasks,
        seed: a.seed,
        blocks: a.blocks,
        moving_obstacles: a.moving_obstacles,
        vehicle_size: a.vehicle_size,
        vehicle_lifetime: a.vehicle_lifetime,
        city_size: a.city_size,
        horizon: a.horizon,
        topology: a.topology,
        base_port: a.base_port,
        name: a.name,
        check: !a.no_check,
        threads: a.threads,
    };
    let mut argv: Vec<String> = std::env::args().collect();
    argv[0] = "cbba-scenario".into();
    let t = Instant::now();
    let g = match generate(&cfg, &shell_line(&argv)) {
        Ok(g) => g,
        Err(e @ Error::Config { .. }) => {
            eprintln!("cbba-scenario: {e}");
            return ExitCode::from(2);
        }
        Err(e) => {
            eprintln!("cbba-scenario: {e}");
            return ExitCode::from(1);
        }
    };
    for n in &g.notes {
        eprintln!("cbba-scenario: note: {n}");
    }
    let sc = &g.scenario;
    let mut summary = format!(
        "cbba-scenario: {}: {} agents, {} tasks, {} static and {} moving obstacles, horizon {} s",
        sc.mission.name,
        sc.agents.len(),
        sc.tasks.len(),
        sc.world.obstacles.len(),
        sc.world.moving_obstacles.len(),
        sc.mission.horizon
    );
    if let Some(r) = &g.reach {
        // The slowest checks, for planner work (a leg's solve cannot be cut short).
        let mut slow: Vec<_> = r.tasks.iter().filter(|t| t.ms >= 1000.0).collect();
        slow.sort_by(|a, b| b.ms.total_cmp(&a.ms));
        for t in slow.iter().take(5) {
            let by = t.reached_by.map_or("none".to_string(), |a| a.to_string());
            eprintln!(
                "cbba-scenario: slow check: task {:?}: {:.1} s, {} legs, reached by agent {by}",
                t.task,
                t.ms / 1e3,
                t.solves
            );
        }
        let (med, max) = r.task_ms();
        summary += &format!(
            "; reachability: {} of {} tasks reached, {} legs solved, {} graphs built in {:.2} s, \
             solves {:.2} s (per task median {:.0} ms, max {:.0} ms)",
            r.tasks.len() - r.dropped().len(),
            r.tasks.len(),
            r.solves(),
            r.graphs,
            r.graph_ms / 1e3,
            r.solve_ms / 1e3,
            med,
            max
        );
    } else {
        summary += "; reachability NOT checked (--no-check)";
    }
    summary += &format!("; {:.2} s in all", t.elapsed().as_secs_f64());
    match &a.out {
        Some(path) => {
            if let Err(e) = std::fs::write(path, &g.text) {
                eprintln!("cbba-scenario: --out {}: cannot write: {e}", path.display());
                return ExitCode::from(2);
            }
        }
        None => print!("{}", g.text),
    }
    eprintln!("{summary}");
    ExitCode::SUCCESS
}
