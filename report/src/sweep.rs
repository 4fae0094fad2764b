//! Fault sweep: one row per run (loss × delay × seed) into `sweep.csv`, and
//! a plot of convergence time against loss, one line per delay.
//!
//! A run is a folder named `loss<L>_delay<D>_seed<S>` (what
//! `scripts/fault-sweep.sh` makes) holding the run's `summary.json`; a
//! folder without one (the report never ran, e.g. the runner was killed)
//! still gives a row, marked not converged, so failures are counted rather
//! than silently missing.

use crate::summary::{Outcome, Summary};
use crate::{ReportError, Result};
use cbba_results::Counters;
use plotters::prelude::*;
use std::collections::BTreeMap;
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// One run of the sweep; a run without a usable summary is the default
/// row (nothing converged, nothing known) with its point and reason.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SweepRow {
    /// The run's point of the sweep, from its folder name.
    pub loss: f64,
    pub delay_ms: f64,
    pub seed: u64,
    /// Every survivor finished with status done.
    pub converged: bool,
    /// The summary's verdicts.
    pub agreed: bool,
    pub complete: bool,
    /// The whole run's verdict (summary `ok`).
    pub ok: bool,
    /// Latest `converged_after_s` (s).
    pub convergence_time_s: Option<f64>,
    /// Latest `agreed_after_s` (s), from the agents' result files.
    pub agreement_time_s: Option<f64>,
    /// The team's counters (the summary's sums).
    pub counters: Counters,
    /// Tasks in some path, of all tasks.
    pub completed: usize,
    pub total_tasks: usize,
    /// The run's wall time (s).
    pub wall_time_s: Option<f64>,
    /// Why the run failed (empty when ok).
    pub reason: String,
}

/// CSV header of [`to_csv`].
pub const CSV_HEADER: &str = "loss,delay_ms,seed,converged,agreed,complete,ok,convergence_time_s,agreement_time_s,messages_sent,messages_received,netem_dropped,completed,total_tasks,wall_time_s,reason";

/// Parses `loss<L>_delay<D>_seed<S>`.
pub fn parse_run_name(name: &str) -> Option<(f64, f64, u64)> {
    let rest = name.strip_prefix("loss")?;
    let (l, rest) = rest.split_once("_delay")?;
    let (d, s) = rest.split_once("_seed")?;
    Some((l.parse().ok()?, d.parse().ok()?, s.parse().ok()?))
}

/// The row of one run folder.
pub fn read_run(dir: &Path) -> Result<SweepRow> {
    let name = dir.file_name().and_then(|n| n.to_str()).unwrap_or_default();
    let (loss, delay_ms, seed) = parse_run_name(name).ok_or_else(|| {
        ReportError::Usage(format!(
            "{}: a sweep run folder must be named loss<L>_delay<D>_seed<S>",
            dir.display()
        ))
    })?;
    let path = dir.join("summary.json");
    let mut row = SweepRow {
        loss,
        delay_ms,
        seed,
        ..SweepRow::default()
    };
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) => {
            row.reason = format!("no summary.json ({e})");
            return Ok(row);
        }
    };
    let s: Summary = match serde_json::from_str(&text) {
        Ok(s) => s,
        Err(e) => {
            row.reason = format!("unreadable summary.json: {e}");
            return Ok(row);
        }
    };
    row.converged = s
        .agents
        .iter()
        .all(|a| matches!(a.status, Outcome::Done | Outcome::Killed));
    row.agreed = s.agreed;
    row.complete = s.complete;
    row.ok = s.ok;
    row.convergence_time_s = s.convergence_time_s.filter(|_| row.converged);
    row.agreement_time_s = s.agreement_time_s.filter(|_| row.converged);
    row.counters = s.counters.clone();
    row.completed = s.completed;
    row.total_tasks = s.total_tasks;
    row.wall_time_s = Some(s.wall_time_s);
    row.reason = s.reason().unwrap_or_default();
    Ok(row)
}

pub(crate) fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\"").replace('\n', " "))
    } else {
        s.to_string()
    }
}

/// The CSV text (header + one line per row, in the given order).
pub fn to_csv(rows: &[SweepRow]) -> String {
    let mut o = String::new();
    let _ = writeln!(o, "{CSV_HEADER}");
    let opt = |v: Option<f64>| v.map_or(String::new(), |x| format!("{x:.3}"));
    for r in rows {
        let _ = writeln!(
            o,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            r.loss,
            r.delay_ms,
            r.seed,
            r.converged,
            r.agreed,
            r.complete,
            r.ok,
            opt(r.convergence_time_s),
            opt(r.agreement_time_s),
            r.counters.messages_sent,
            r.counters.messages_received,
            r.counters.netem_dropped,
            r.completed,
            r.total_tasks,
            opt(r.wall_time_s),
            csv_field(&r.reason)
        );
    }
    o
}

/// Mean convergence time per (delay, loss) over converged runs, and the
/// count of runs / converged runs.
fn aggregate(rows: &[SweepRow]) -> BTreeMap<(u64, u64), (f64, usize, usize)> {
    // Keys as bits of non-negative floats sort like the floats.
    let mut m: BTreeMap<(u64, u64), (f64, usize, usize)> = BTreeMap::new();
    for r in rows {
        let e = m
            .entry((r.delay_ms.to_bits(), r.loss.to_bits()))
            .or_insert((0.0, 0, 0));
        e.1 += 1;
        if let Some(t) = r.convergence_time_s {
            e.0 += t;
            e.2 += 1;
        }
    }
    for v in m.values_mut() {
        if v.2 > 0 {
            v.0 /= v.2 as f64;
        }
    }
    m
}

/// A text table: mean convergence time per cell, `converged/runs`.
pub fn render(rows: &[SweepRow]) -> String {
    let agg = aggregate(rows);
    let mut losses: Vec<f64> = rows.iter().map(|r| r.loss).collect();
    losses.sort_by(f64::total_cmp);
    losses.dedup();
    let mut delays: Vec<f64> = rows.iter().map(|r| r.delay_ms).collect();
    delays.sort_by(f64::total_cmp);
    delays.dedup();
    let mut o = String::new();
    let _ = write!(o, "{:>10}", "delay\\loss");
    for l in &losses {
        let _ = write!(o, "  {:>16}", l);
    }
    let _ = writeln!(o);
    for d in &delays {
        let _ = write!(o, "{:>8}ms", d);
        for l in &losses {
            let cell = agg
                .get(&(d.to_bits(), l.to_bits()))
                .map_or("-".into(), |(t, n, c)| {
                    if *c > 0 {
                        format!("{t:.2} s {c}/{n}")
                    } else {
                        format!("- 0/{n}")
                    }
                });
            let _ = write!(o, "  {cell:>16}");
        }
        let _ = writeln!(o);
    }
    let _ = writeln!(
        o,
        "(mean convergence time over converged runs, converged/runs)"
    );
    o
}

/// Convergence time against loss, one line per delay (means), every
/// converged run as a dot, runs that did not converge as red crosses on the
/// top edge.
pub fn plot(rows: &[SweepRow], path: &Path, title: &str) -> Result<()> {
    let e = |m: String| ReportError::Plot {
        path: path.to_path_buf(),
        message: m,
    };
    let agg = aggregate(rows);
    let max_loss = rows.iter().map(|r| r.loss).fold(0.0, f64::max).max(0.1);
    let max_t = rows
        .iter()
        .filter_map(|r| r.convergence_time_s)
        .fold(0.0, f64::max)
        .max(1.0)
        * 1.15;
    let root = SVGBackend::new(path, (900, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(x.to_string()))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(55)
        .build_cartesian_2d(-0.02..max_loss * 1.05, 0.0..max_t)
        .map_err(|x| e(x.to_string()))?;
    chart
        .configure_mesh()
        .x_desc("loss probability")
        .y_desc("convergence time (s)")
        .draw()
        .map_err(|x| e(x.to_string()))?;
    let mut delays: Vec<u64> = agg.keys().map(|k| k.0).collect();
    delays.dedup();
    for (i, d) in delays.iter().enumerate() {
        let colour = crate::plot::agent_colour(i);
        let d_ms = f64::from_bits(*d);
        let line: Vec<(f64, f64)> = agg
            .iter()
            .filter(|(k, v)| k.0 == *d && v.2 > 0)
            .map(|(k, v)| (f64::from_bits(k.1), v.0))
            .collect();
        let label = format!("delay {d_ms} ms (mean)");
        crate::plot::labelled_line(&mut chart, line.clone(), colour, label).map_err(e)?;
        let dots: Vec<(f64, f64)> = rows
            .iter()
            .filter(|r| r.delay_ms.to_bits() == *d)
            .filter_map(|r| r.convergence_time_s.map(|t| (r.loss, t)))
            .collect();
        crate::plot::dots(&mut chart, dots, colour).map_err(e)?;
    }
    let failed: Vec<(f64, f64)> = rows
        .iter()
        .filter(|r| r.convergence_time_s.is_none())
        .map(|r| (r.loss, max_t * 0.97))
        .collect();
    crate::plot::failures(&mut chart, failed, "did not converge").map_err(e)?;
    crate::plot::legend(&mut chart, SeriesLabelPosition::UpperLeft).map_err(e)?;
    root.present().map_err(|x| e(x.to_string()))?;
    Ok(())
}

/// Rows of every run folder, sorted by (loss, delay, seed).
pub fn read_runs(dirs: &[PathBuf]) -> Result<Vec<SweepRow>> {
    let mut rows = dirs
        .iter()
        .map(|d| read_run(d))
        .collect::<Result<Vec<_>>>()?;
    rows.sort_by(|a, b| {
        a.loss
            .total_cmp(&b.loss)
            .then(a.delay_ms.total_cmp(&b.delay_ms))
            .then(a.seed.cmp(&b.seed))
    });
    Ok(rows)
}
