//! `stgcs plan --config F --from agent:N|task:NAME --to task:NAME
//! [--depart SECONDS] [--agent N] [--export FILE]`: plans one ST-GCS leg and
//! prints its result as JSON; `--export` writes the `stgcs-problem/1` file.
//! Bad arguments, unknown names and bad files exit with code 2.

use std::process::ExitCode;
use std::sync::Arc;

use clap::{Parser, Subcommand};
use serde_json::json;
use stgcs::{
    Departure, GcsProblem, GcsResult, GcsSource, GcsTarget, Planner, PlannerSettings, Target,
    WorldGraph,
};

#[derive(Parser)]
#[command(name = "stgcs", about = "Space-Time GCS planner in 3D+time")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Plan one leg and print its result as JSON.
    Plan {
        /// Scenario file (TOML).
        #[arg(long)]
        config: std::path::PathBuf,
        /// `agent:N` (its start) or `task:NAME` (its position at the departure time).
        #[arg(long)]
        from: String,
        /// `task:NAME`.
        #[arg(long)]
        to: String,
        /// Departure time (s). Default 0.
        #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
        depart: f64,
        /// Agent whose speed and radius are used (default: N of `agent:N`, else 0).
        #[arg(long)]
        agent: Option<usize>,
        /// Write the solved problem as `stgcs-problem/1` JSON here.
        #[arg(long)]
        export: Option<std::path::PathBuf>,
    },
}

fn fail(msg: impl std::fmt::Display) -> ExitCode {
    eprintln!("stgcs: {msg}");
    ExitCode::from(2)
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    let Cmd::Plan {
        config,
        from,
        to,
        depart,
        agent,
        export,
    } = cli.cmd;
    let sc = match scenario::Scenario::load(&config) {
        Ok(s) => s,
        Err(e) => return fail(e),
    };
    if !depart.is_finite() || depart < 0.0 || depart > sc.mission.horizon {
        return fail(format!(
            "--depart {depart}: must be within the horizon [0, {}]",
            sc.mission.horizon
        ));
    }
    let task_named = |spec: &str, flag: &str| -> Result<usize, String> {
        let name = spec
            .strip_prefix("task:")
            .ok_or_else(|| format!("{flag} {spec:?}: expected task:NAME"))?;
        sc.task_index(name).ok_or_else(|| {
            let names: Vec<&str> = sc.tasks.iter().map(|t| t.name.as_str()).collect();
            format!(
                "{flag} {spec:?}: {}: no task named {name:?} (tasks: {names:?})",
                sc.source.display()
            )
        })
    };
    let (position, default_agent) = if let Some(n) = from.strip_prefix("agent:") {
        let id: usize = match n.parse() {
            Ok(i) => i,
            Err(_) => return fail(format!("--from {from:?}: expected agent:N with N a number")),
        };
        match sc.agent(id) {
            Ok(a) => (a.start, id),
            Err(e) => return fail(format!("--from {from:?}: {e}")),
        }
    } else if from.starts_with("task:") {
        match task_named(&from, "--from") {
            Ok(i) => (sc.tasks[i].position_at(depart), 0),
            Err(e) => return fail(e),
        }
    } else {
        return fail(format!("--from {from:?}: expected agent:N or task:NAME"));
    };
    let to_task = match task_named(&to, "--to") {
        Ok(i) => i,
        Err(e) => return fail(e),
    };
    let agent_id = agent.unwrap_or(default_agent);
    let radius = match sc.agent(agent_id) {
        Ok(a) => a.radius,
        Err(e) => return fail(format!("--agent: {e}")),
    };
    let graph = match WorldGraph::build(&sc, radius) {
        Ok(g) => Arc::new(g),
        Err(e) => return fail(format!("{}: {e}", sc.source.display())),
    };
    let planner = match Planner::new(graph.clone(), PlannerSettings::from_scenario(&sc, agent_id)) {
        Ok(p) => p,
        Err(e) => return fail(format!("{}: {e}", sc.source.display())),
    };
    let dep = Departure {
        position,
        time: depart,
    };
    let target = Target::from_task(&sc.tasks[to_task]);
    let leg = planner.plan_with_problem(&dep, &target);
    let p = &leg.plan;
    let out = json!({
        "status": p.status,
        "cost": p.cost,
        "lower_bound": p.lower_bound,
        "bound_source": p.bound_source,
        "reason": p.reason,
        "arrival_time": p.arrival_time,
        "solve_ms": p.solve_ms,
        "num_sets": p.num_sets,
        "num_edges": p.num_edges,
    });
    println!("{out}");
    if let Some(path) = export {
        let (prob, res) = match (leg.problem, leg.result) {
            (Some(pr), Some(r)) => (pr, r),
            // Pruning proved the leg infeasible: export the empty graph.
            _ => empty_problem(&planner, &dep, &target),
        };
        let text = match serde_json::to_string_pretty(&stgcs::export_json(&prob, &res)) {
            Ok(t) => t,
            Err(e) => return fail(format!("--export: {e}")),
        };
        if let Err(e) = std::fs::write(&path, text + "\n") {
            return fail(format!("--export {}: cannot write: {e}", path.display()));
        }
    }
    ExitCode::SUCCESS
}

/// The empty graph of a leg that pruning proved infeasible.
fn empty_problem(planner: &Planner, dep: &Departure, t: &Target) -> (GcsProblem, GcsResult) {
    let st = planner.settings();
    let p = GcsProblem {
        order: st.order,
        max_speed: st.max_speed,
        min_dt: st.min_dt,
        weights: st.weights,
        sets: vec![],
        edges: vec![],
        source: GcsSource {
            point: [dep.position[0], dep.position[1], dep.position[2], dep.time],
            sets: vec![],
        },
        target: GcsTarget::task_line(t, t.window[0], t.window[1], vec![]),
        options: st.gcs_options(),
    };
    (p, GcsResult::unsolved(0, 0))
}
