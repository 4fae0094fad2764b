//! # cbba-report: the mission report of cbba-stgcs (docs/DESIGN.md §8)
//!
//! After a run, every agent process has written `<out>/agent-<id>.json`
//! ([`cbba_results::AgentResult`]; this crate builds without zenoh). This crate merges them into one [`Summary`]
//! (`<out>/summary.json`), judges the run, prints a table and draws
//! pictures.
//!
//! ## Model of a correct run
//!
//! Let S be the survivors (agents not SIGKILLed by the runner), zᵢ ∈
//! (agents ∪ {∅})ᵀ agent i's final winner vector, yᵢ its winning bids and
//! pᵢ its path (execution order) with arrival times aᵢ. The run is **ok**
//! iff
//!
//! 1. every i ∈ S ended with status `done`;
//! 2. **agreement**: digest(yᵢ, zᵢ) and (yᵢ, zᵢ) are equal for all i ∈ S;
//! 3. **conflict-free**: the pᵢ are disjoint, j ∈ pᵢ ⇔ zⱼ = i for i ∈ S,
//!    |pᵢ| ≤ capacityᵢ and pᵢ is a permutation of the bundle bᵢ;
//! 4. **complete**: no zⱼ is a killed agent, and zⱼ = ∅ only when every
//!    survivor's bundle is full;
//! 5. **verified**: each committed trajectory (a chain of Bezier curves in
//!    (x, y, z, t)) passes [`stgcs::verify::verify_trajectory`] (clearance
//!    from static and moving obstacles, speed, bounds, horizon, task met at
//!    its claimed time), starts at the agent's start, and its arrivals equal
//!    the arrivals the bids were computed with (with `planner.bids =
//!    "straight-line"` the difference is a note: those bids are estimates);
//! 6. **separated**: ‖sᵢ(t) − sₖ(t)‖ ≥ rᵢ + rₖ + margin (scenario
//!    `planner.separation_margin`) for every pair of survivors and every t
//!    in [0, horizon], checked exactly in continuous time by
//!    [`check_separation`] (branch and bound with speed and acceleration
//!    bounds from the control points, tolerance [`SEPARATION_TOL_M`]),
//!    independently of the planner; measured but not required when
//!    `planner.deconflict = false`.
//!
//! Mission duration is the latest task
//! arrival; convergence time the latest `converged_after_s` of a survivor,
//! agreement time the latest `agreed_after_s`: facts from the result files,
//! never from logs. Conditions 2–6 are one checker,
//! [`check`], which the coordinator-free tests use too.
//!
//! ## Pictures
//!
//! [`draw_all`] writes SVGs (plotters, no fonts needed): `top-view.svg`,
//! `side-view-xz.svg`, `side-view-yz.svg`, `space-time-x.svg`,
//! `space-time-y.svg`. [`read_runs`], [`sweep_csv`] and [`plot_sweep`] aggregate fault-sweep runs into a CSV
//! and a convergence-time plot; [`read_scale_run`], [`render_scale`],
//! [`scale_markdown`] and [`plot_scale`] do the same for the scaling bench
//! (`scripts/scale-bench.sh`): figures per mission size and a plot of them;
//! [`read_compare_run`], [`compare_markdown`], [`compare_csv`] and
//! [`plot_compare`] put runs with ST-GCS and straight-line bids side by side
//! (`scripts/compare-bids.sh`).

mod check;
mod compare;
mod error;
mod files;
mod plot;
mod scale;
mod separation;
mod summary;
mod sweep;
mod table;
mod traj;
mod verify;

pub use check::{check, AgreedTask, Invariants};
pub use compare::{
    markdown as compare_markdown, plot as plot_compare, read_compare_run, render as render_compare,
    to_csv as compare_csv, CompareRow, COMPARE_CSV_HEADER,
};
pub use error::{ReportError, Result};
pub use files::{agent_file_path, read_agent_file, AgentFile};
pub use plot::{agent_colour, clip_rect, clip_segment, convex_hull, draw_all};
pub use scale::{
    groups as scale_groups, markdown as scale_markdown, median, plot as plot_scale, read_scale_run,
    render as render_scale, run_from_summary, to_csv as scale_csv, ScaleGroup, ScaleRun,
    SCALE_CSV_HEADER,
};
pub use separation::{check_separation, Separation, SeparationCheck, SEPARATION_TOL_M};
pub use summary::{
    summarize, summarize_dir, AgentSummary, DoubleAssignment, Outcome, RunInfo, Summary,
    TaskSummary,
};
pub use sweep::{
    parse_run_name, plot as plot_sweep, read_run, read_runs, render as render_sweep,
    to_csv as sweep_csv, SweepRow, CSV_HEADER,
};
pub use table::render as render_table;
pub use traj::{bezier, Trajectory};
pub use verify::{verify_agent, AgentVerification, TrajectoryChecks, Verification};

/// The trajectories of the survivors with a usable result (for pictures).
pub fn trajectories(
    scenario: &scenario::Scenario,
    dir: &std::path::Path,
    summary: &Summary,
) -> Vec<Trajectory> {
    summary
        .agents
        .iter()
        .filter(|a| a.status != Outcome::Killed)
        .filter_map(|a| match read_agent_file(scenario, dir, a.id) {
            AgentFile::Loaded(r) => Some(Trajectory::from_result(&r, scenario.agents[a.id].start)),
            _ => None,
        })
        .collect()
}

/// Writes `summary.json` (pretty, via a temporary file and a rename).
pub fn write_summary(dir: &std::path::Path, summary: &Summary) -> Result<std::path::PathBuf> {
    let path = dir.join("summary.json");
    let tmp = dir.join(".summary.json.tmp");
    let json = serde_json::to_vec_pretty(summary).map_err(|e| ReportError::Io {
        path: path.clone(),
        source: std::io::Error::other(e),
    })?;
    std::fs::write(&tmp, json)
        .and_then(|()| std::fs::rename(&tmp, &path))
        .map_err(|source| ReportError::Io {
            path: path.clone(),
            source,
        })?;
    Ok(path)
}
