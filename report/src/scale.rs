//! Scaling bench: one row per mission run (what `scripts/scale-bench.sh`
//! makes), medians per mission over repeated runs, a text table, a
//! Markdown table for the README, a CSV and a plot.
//!
//! A run is a folder holding the run's `summary.json` (written by
//! `cbba-report mission`) and, optionally, `loadavg` (a copy of
//! `/proc/loadavg` taken just before launch: the machine is shared, so each
//! figure carries the load it was measured under). A folder without a
//! usable `summary.json` still gives a row, marked failed with the reason,
//! so failures are counted rather than silently missing.

use crate::summary::{Outcome, Summary};
use crate::sweep::csv_field;
use crate::table::{columns, yes};
use crate::{ReportError, Result};
use cbba_results::Counters;
use plotters::prelude::*;
use std::collections::BTreeMap;
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// One mission run; a run without a usable summary is the default row
/// (zeros, nothing known, not ok) with its folder, name and reason.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ScaleRun {
    /// The run folder.
    pub dir: PathBuf,
    /// `[mission] name` (the folder name when there is no summary).
    pub mission: String,
    /// Agents in the scenario (0 without a summary).
    pub agents: usize,
    /// Tasks in the scenario (0 without a summary).
    pub tasks: usize,
    /// 1-minute load average at launch (`<dir>/loadavg`), when recorded.
    pub load1: Option<f64>,
    /// Launch to last exit (s).
    pub wall_time_s: Option<f64>,
    /// When the last agent knew the team agreed (s after its start).
    pub agreement_time_s: Option<f64>,
    /// Last change of any agent's state (s after its start).
    pub convergence_time_s: Option<f64>,
    /// Median first-bundle time over the agents that built one.
    pub first_bundle_median_s: Option<f64>,
    /// Largest first-bundle time over the agents that built one.
    pub first_bundle_max_s: Option<f64>,
    /// The team's counters (the summary's sums).
    pub counters: Counters,
    /// Every survivor ended with status done.
    pub all_done: bool,
    /// The summary's verdicts on agreement, conflicts and verification.
    pub agreed: bool,
    pub conflict_free: bool,
    pub verified: bool,
    /// Tasks in some path, of all tasks (the generator drops tasks no agent
    /// reaches, so in a generated city all tasks are reachable).
    pub completed: usize,
    /// The report's verdict (`Summary::ok`).
    pub ok: bool,
    /// Why not ok (empty when ok).
    pub reason: String,
}

/// Median (mean of the middle two for an even count); `None` when empty.
pub fn median(mut v: Vec<f64>) -> Option<f64> {
    v.retain(|x| x.is_finite());
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    })
}

/// The row of one summary (`load1` as recorded next to it).
pub fn run_from_summary(dir: &Path, s: &Summary, load1: Option<f64>) -> ScaleRun {
    let firsts: Vec<f64> = s.agents.iter().filter_map(|a| a.first_bundle_s).collect();
    let all_done = s
        .agents
        .iter()
        .all(|a| matches!(a.status, Outcome::Done | Outcome::Killed));
    ScaleRun {
        dir: dir.to_path_buf(),
        mission: s.mission.clone(),
        agents: s.agents.len(),
        tasks: s.total_tasks,
        load1,
        wall_time_s: Some(s.wall_time_s),
        agreement_time_s: s.agreement_time_s,
        convergence_time_s: s.convergence_time_s,
        first_bundle_median_s: median(firsts.clone()),
        first_bundle_max_s: firsts.into_iter().reduce(f64::max),
        counters: s.counters.clone(),
        all_done,
        agreed: s.agreed,
        conflict_free: s.conflict_free,
        verified: s.verification.ok,
        completed: s.completed,
        ok: s.ok,
        reason: s.reason().unwrap_or_default(),
    }
}

/// The first field of `<dir>/loadavg`, if there is one.
fn read_load(dir: &Path) -> Option<f64> {
    std::fs::read_to_string(dir.join("loadavg"))
        .ok()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

/// The row of one run folder; a missing or unreadable summary is a failed
/// row (named after the folder's parent, the mission folder of the bench).
pub fn read_scale_run(dir: &Path) -> ScaleRun {
    let load1 = read_load(dir);
    let path = dir.join("summary.json");
    let failed = |reason: String| {
        let name = dir
            .parent()
            .and_then(|p| p.file_name())
            .or_else(|| dir.file_name())
            .and_then(|n| n.to_str())
            .unwrap_or("?")
            .to_string();
        ScaleRun {
            dir: dir.to_path_buf(),
            mission: name,
            load1,
            reason,
            ..ScaleRun::default()
        }
    };
    match std::fs::read_to_string(&path) {
        Err(e) => failed(format!("no summary.json ({e})")),
        Ok(text) => match serde_json::from_str::<Summary>(&text) {
            Err(e) => failed(format!("unreadable summary.json: {e}")),
            Ok(s) => run_from_summary(dir, &s, load1),
        },
    }
}

/// One mission over its runs: medians of the figures of every run (times
/// of failed runs included: a failure's wall time is a real cost), and how
/// many runs were ok.
#[derive(Debug, Clone, PartialEq)]
pub struct ScaleGroup {
    /// The runs' mission name.
    pub mission: String,
    /// Its size, the largest any run reported (0 when none had a summary).
    pub agents: usize,
    pub tasks: usize,
    /// Runs of this mission, and how many of them were ok.
    pub runs: usize,
    pub ok_runs: usize,
    /// Median load average at launch.
    pub load1: Option<f64>,
    /// Median wall time (s).
    pub wall_time_s: Option<f64>,
    /// Range of the wall times (min, max) over the runs.
    pub wall_range_s: Option<(f64, f64)>,
    /// Medians of the runs' agreement and first-bundle times (s).
    pub agreement_time_s: Option<f64>,
    pub first_bundle_median_s: Option<f64>,
    pub first_bundle_max_s: Option<f64>,
    /// Medians of the team counters, over the runs with a summary.
    pub gcs_solves: Option<f64>,
    pub cache_hits: Option<f64>,
    pub bid_pruned: Option<f64>,
    pub bid_candidates: Option<f64>,
    pub messages_sent: Option<f64>,
    /// Reasons of the failed runs, distinct, in run order.
    pub reasons: Vec<String>,
}

/// Groups runs by mission with medians, smallest problem (agents × tasks)
/// first, then by name; missions of unknown size (no summary) last.
pub fn groups(runs: &[ScaleRun]) -> Vec<ScaleGroup> {
    let mut gs = groups_in_order(runs);
    let key = |g: &ScaleGroup| {
        (
            g.agents * g.tasks == 0,
            g.agents * g.tasks,
            g.mission.clone(),
        )
    };
    gs.sort_by_key(key);
    gs
}

/// [`groups`] in order of first appearance.
fn groups_in_order(runs: &[ScaleRun]) -> Vec<ScaleGroup> {
    let mut order: Vec<String> = Vec::new();
    let mut by: BTreeMap<String, Vec<&ScaleRun>> = BTreeMap::new();
    for r in runs {
        if !by.contains_key(&r.mission) {
            order.push(r.mission.clone());
        }
        by.entry(r.mission.clone()).or_default().push(r);
    }
    order
        .into_iter()
        .map(|m| {
            let rs = &by[&m];
            let med = |f: &dyn Fn(&ScaleRun) -> Option<f64>| {
                median(rs.iter().filter_map(|r| f(r)).collect())
            };
            // Counters only of runs that produced a summary.
            let medc = |f: &dyn Fn(&ScaleRun) -> u64| {
                median(
                    rs.iter()
                        .filter(|r| r.agents > 0)
                        .map(|r| f(r) as f64)
                        .collect(),
                )
            };
            let walls: Vec<f64> = rs.iter().filter_map(|r| r.wall_time_s).collect();
            let mut reasons: Vec<String> = Vec::new();
            for r in rs.iter().filter(|r| !r.ok) {
                if !reasons.contains(&r.reason) {
                    reasons.push(r.reason.clone());
                }
            }
            ScaleGroup {
                mission: m.clone(),
                agents: rs.iter().map(|r| r.agents).max().unwrap_or(0),
                tasks: rs.iter().map(|r| r.tasks).max().unwrap_or(0),
                runs: rs.len(),
                ok_runs: rs.iter().filter(|r| r.ok).count(),
                load1: med(&|r| r.load1),
                wall_time_s: med(&|r| r.wall_time_s),
                wall_range_s: walls
                    .iter()
                    .copied()
                    .reduce(f64::min)
                    .zip(walls.iter().copied().reduce(f64::max)),
                agreement_time_s: med(&|r| r.agreement_time_s),
                first_bundle_median_s: med(&|r| r.first_bundle_median_s),
                first_bundle_max_s: med(&|r| r.first_bundle_max_s),
                gcs_solves: medc(&|r| r.counters.gcs_solves),
                cache_hits: medc(&|r| r.counters.cache_hits),
                bid_pruned: medc(&|r| r.counters.bid_pruned),
                bid_candidates: medc(&|r| r.counters.bid_candidates),
                messages_sent: medc(&|r| r.counters.messages_sent),
                reasons,
            }
        })
        .collect()
}

fn secs(v: Option<f64>) -> String {
    v.map_or("-".into(), |x| format!("{x:.2}"))
}

fn count(v: Option<f64>) -> String {
    v.map_or("-".into(), |x| format!("{x:.0}"))
}

/// The text the bench prints: every run, then the medians per mission.
pub fn render(runs: &[ScaleRun]) -> String {
    let mut o = String::new();
    let rows: Vec<Vec<String>> = runs
        .iter()
        .map(|r| {
            vec![
                r.mission.clone(),
                format!("{}x{}", r.agents, r.tasks),
                r.load1.map_or("-".into(), |l| format!("{l:.1}")),
                secs(r.wall_time_s),
                secs(r.agreement_time_s),
                format!(
                    "{} / {}",
                    secs(r.first_bundle_median_s),
                    secs(r.first_bundle_max_s)
                ),
                r.counters.gcs_solves.to_string(),
                r.counters.cache_hits.to_string(),
                format!("{}/{}", r.counters.bid_pruned, r.counters.bid_candidates),
                r.counters.messages_sent.to_string(),
                yes(r.all_done).into(),
                yes(r.agreed).into(),
                yes(r.conflict_free).into(),
                yes(r.verified).into(),
                format!("{}/{}", r.completed, r.tasks),
                if r.ok {
                    "OK".into()
                } else {
                    format!("FAILED: {}", r.reason)
                },
            ]
        })
        .collect();
    let head = [
        "mission",
        "agents x tasks",
        "load",
        "wall s",
        "agreed s",
        "first bids s (median / max)",
        "solves",
        "cache hits",
        "pruned",
        "messages",
        "all done",
        "agreed",
        "conflict-free",
        "verified",
        "assigned",
        "result",
    ];
    let _ = writeln!(o, "runs:");
    o.push_str(&columns(&head, &rows));
    let _ = writeln!(o);
    let _ = writeln!(o, "medians per mission:");
    let rows: Vec<Vec<String>> = groups(runs)
        .iter()
        .map(|g| {
            vec![
                g.mission.clone(),
                format!("{}x{}", g.agents, g.tasks),
                g.load1.map_or("-".into(), |l| format!("{l:.1}")),
                format!(
                    "{}{}",
                    secs(g.wall_time_s),
                    g.wall_range_s
                        .filter(|_| g.runs > 1)
                        .map_or(String::new(), |(a, b)| format!(" ({a:.1}-{b:.1})"))
                ),
                secs(g.agreement_time_s),
                format!(
                    "{} / {}",
                    secs(g.first_bundle_median_s),
                    secs(g.first_bundle_max_s)
                ),
                count(g.gcs_solves),
                count(g.cache_hits),
                format!("{}/{}", count(g.bid_pruned), count(g.bid_candidates)),
                count(g.messages_sent),
                format!("{}/{}", g.ok_runs, g.runs),
            ]
        })
        .collect();
    let head = [
        "mission",
        "agents x tasks",
        "load",
        "wall s (range)",
        "agreed s",
        "first bids s (median / max)",
        "solves",
        "cache hits",
        "pruned",
        "messages",
        "ok runs",
    ];
    o.push_str(&columns(&head, &rows));
    for g in groups(runs) {
        for r in &g.reasons {
            let _ = writeln!(o, "{}: failed run: {r}", g.mission);
        }
    }
    o
}

/// The README's scaling table (medians per mission).
pub fn markdown(runs: &[ScaleRun]) -> String {
    let mut o = String::new();
    let _ = writeln!(
        o,
        "| mission | agents × tasks | wall s (range) | agreement s | first bids s, median / max | solves | cache hits | pruned / candidates | messages | ok runs | load |"
    );
    let _ = writeln!(o, "|---|---|---|---|---|---|---|---|---|---|---|");
    for g in groups(runs) {
        let _ = writeln!(
            o,
            "| {} | {} × {} | {}{} | {} | {} / {} | {} | {} | {} / {} | {} | {}/{} | {} |",
            g.mission,
            g.agents,
            g.tasks,
            secs(g.wall_time_s),
            g.wall_range_s
                .filter(|_| g.runs > 1)
                .map_or(String::new(), |(a, b)| format!(" ({a:.1}–{b:.1})")),
            secs(g.agreement_time_s),
            secs(g.first_bundle_median_s),
            secs(g.first_bundle_max_s),
            count(g.gcs_solves),
            count(g.cache_hits),
            count(g.bid_pruned),
            count(g.bid_candidates),
            count(g.messages_sent),
            g.ok_runs,
            g.runs,
            g.load1.map_or("-".into(), |l| format!("{l:.1}")),
        );
    }
    o
}

/// CSV header of [`to_csv`].
pub const SCALE_CSV_HEADER: &str = "mission,agents,tasks,run_dir,load1,wall_time_s,agreement_time_s,convergence_time_s,first_bundle_median_s,first_bundle_max_s,gcs_solves,cache_hits,bid_candidates,bid_solved,bid_pruned,messages_sent,all_done,agreed,conflict_free,verified,completed,ok,reason";

/// One CSV line per run.
pub fn to_csv(runs: &[ScaleRun]) -> String {
    let opt = |v: Option<f64>| v.map_or(String::new(), |x| format!("{x:.3}"));
    let mut o = String::new();
    let _ = writeln!(o, "{SCALE_CSV_HEADER}");
    for r in runs {
        let _ = writeln!(
            o,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            csv_field(&r.mission),
            r.agents,
            r.tasks,
            csv_field(&r.dir.display().to_string()),
            opt(r.load1),
            opt(r.wall_time_s),
            opt(r.agreement_time_s),
            opt(r.convergence_time_s),
            opt(r.first_bundle_median_s),
            opt(r.first_bundle_max_s),
            r.counters.gcs_solves,
            r.counters.cache_hits,
            r.counters.bid_candidates,
            r.counters.bid_solved,
            r.counters.bid_pruned,
            r.counters.messages_sent,
            r.all_done,
            r.agreed,
            r.conflict_free,
            r.verified,
            r.completed,
            r.ok,
            csv_field(&r.reason)
        );
    }
    o
}

/// Two panels against problem size (agents × tasks), all axes log scale:
/// left the times (wall, agreement, slowest first bids; medians per
/// mission, every run as a dot, failed runs as red crosses), right the
/// counts (leg solves, pruned candidates, messages sent; medians).
/// Missions are labelled by name.
pub fn plot(runs: &[ScaleRun], path: &Path, title: &str) -> Result<()> {
    let e = |m: String| ReportError::Plot {
        path: path.to_path_buf(),
        message: m,
    };
    let gs: Vec<ScaleGroup> = groups(runs)
        .into_iter()
        .filter(|g| g.agents > 0 && g.tasks > 0)
        .collect();
    if gs.is_empty() {
        return Err(e("no run with a summary to plot".into()));
    }
    let size = |a: usize, t: usize| (a * t) as f64;
    let xs: Vec<f64> = gs.iter().map(|g| size(g.agents, g.tasks)).collect();
    let x_lo = xs.iter().copied().fold(f64::INFINITY, f64::min) / 2.0;
    let x_hi = xs.iter().copied().fold(0.0, f64::max) * 2.0;
    let t_hi = runs
        .iter()
        .flat_map(|r| [r.wall_time_s, r.agreement_time_s, r.first_bundle_max_s])
        .flatten()
        .fold(1.0, f64::max)
        * 2.0;
    // Log scale: a 2 s mission and a 200 s one on one chart.
    let t_lo = runs
        .iter()
        .flat_map(|r| [r.wall_time_s, r.agreement_time_s, r.first_bundle_max_s])
        .flatten()
        .filter(|&t| t > 0.0)
        .fold(t_hi, f64::min)
        .min(1.0)
        / 2.0;
    let c_hi = runs
        .iter()
        .flat_map(|r| [r.counters.gcs_solves, r.counters.messages_sent])
        .fold(10, u64::max) as f64
        * 3.0;

    let root = SVGBackend::new(path, (1200, 520)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(x.to_string()))?;
    let root = root
        .titled(title, ("sans-serif", 20))
        .map_err(|x| e(x.to_string()))?;
    let (left, right) = root.split_horizontally(600);

    // Times.
    let mut chart = ChartBuilder::on(&left)
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(55)
        .build_cartesian_2d((x_lo..x_hi).log_scale(), (t_lo..t_hi).log_scale())
        .map_err(|x| e(x.to_string()))?;
    chart
        .configure_mesh()
        .x_desc("agents × tasks")
        .y_desc("seconds")
        .draw()
        .map_err(|x| e(x.to_string()))?;
    type Pick = fn(&ScaleGroup) -> Option<f64>;
    type PickRun = fn(&ScaleRun) -> Option<f64>;
    let series: [(&str, Pick, PickRun, RGBColor); 3] = [
        (
            "wall, launch to last exit",
            |g| g.wall_time_s,
            |r| r.wall_time_s,
            crate::plot::agent_colour(0),
        ),
        (
            "agreement known",
            |g| g.agreement_time_s,
            |r| r.agreement_time_s,
            crate::plot::agent_colour(1),
        ),
        (
            "first bids, slowest agent",
            |g| g.first_bundle_max_s,
            |r| r.first_bundle_max_s,
            crate::plot::agent_colour(2),
        ),
    ];
    for (label, pick, pick_run, colour) in series {
        let line: Vec<(f64, f64)> = gs
            .iter()
            .filter_map(|g| pick(g).map(|v| (size(g.agents, g.tasks), v.max(t_lo))))
            .collect();
        crate::plot::labelled_line(&mut chart, line, colour, label).map_err(e)?;
        let dots: Vec<(f64, f64)> = runs
            .iter()
            .filter(|r| r.agents > 0)
            .filter_map(|r| pick_run(r).map(|v| (size(r.agents, r.tasks), v.max(t_lo))))
            .collect();
        crate::plot::dots(&mut chart, dots, colour).map_err(e)?;
    }
    let failed: Vec<(f64, f64)> = runs
        .iter()
        .filter(|r| !r.ok && r.agents > 0)
        .map(|r| (size(r.agents, r.tasks), r.wall_time_s.unwrap_or(t_hi * 0.9)))
        .collect();
    crate::plot::failures(&mut chart, failed, "failed run (wall)").map_err(e)?;
    chart
        .draw_series(gs.iter().filter_map(|g| {
            g.wall_time_s.map(|w| {
                Text::new(
                    format!("{} ({}×{})", g.mission, g.agents, g.tasks),
                    (size(g.agents, g.tasks), w * 1.15),
                    ("sans-serif", 12),
                )
            })
        }))
        .map_err(|x| e(x.to_string()))?;
    crate::plot::legend(&mut chart, SeriesLabelPosition::UpperLeft).map_err(e)?;

    // Counts.
    let mut chart = ChartBuilder::on(&right)
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(55)
        .build_cartesian_2d((x_lo..x_hi).log_scale(), (1.0..c_hi).log_scale())
        .map_err(|x| e(x.to_string()))?;
    chart
        .configure_mesh()
        .x_desc("agents × tasks")
        .y_desc("count (medians)")
        .draw()
        .map_err(|x| e(x.to_string()))?;
    let counts: [(&str, Pick, RGBColor); 3] = [
        ("leg solves", |g| g.gcs_solves, crate::plot::agent_colour(3)),
        (
            "pruned candidates",
            |g| g.bid_pruned,
            crate::plot::agent_colour(4),
        ),
        (
            "messages sent",
            |g| g.messages_sent,
            crate::plot::agent_colour(5),
        ),
    ];
    for (label, pick, colour) in counts {
        let pts: Vec<(f64, f64)> = gs
            .iter()
            .filter_map(|g| pick(g).map(|v| (size(g.agents, g.tasks), v.max(1.0))))
            .collect();
        crate::plot::labelled_line(&mut chart, pts.clone(), colour, label).map_err(e)?;
        chart
            .draw_series(pts.into_iter().map(|p| Circle::new(p, 4, colour.filled())))
            .map_err(|x| e(x.to_string()))?;
    }
    crate::plot::legend(&mut chart, SeriesLabelPosition::UpperLeft).map_err(e)?;
    root.present().map_err(|x| e(x.to_string()))?;
    Ok(())
}
