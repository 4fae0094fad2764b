//! Bid comparison (`scripts/compare-bids.sh`, issue 27): the same worlds
//! and seeds allocated with ST-GCS bids and with straight-line bids, one row
//! per run into `compare.md` and `compare.csv`, and grouped bars of tasks
//! done, mission duration, total cost and agreement time into
//! `compare.svg`.

use crate::summary::Summary;
use crate::sweep::csv_field;
use crate::table::columns;
use crate::{ReportError, Result};
use plotters::prelude::*;
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// One run: what the table and the plot show.
#[derive(Debug, Clone, PartialEq)]
pub struct CompareRow {
    /// The world it ran on (the script's label, else the mission name).
    pub config: String,
    /// `planner.bids` of the run (`?` when the summary does not say).
    pub bids: String,
    /// Tasks in some survivor's path, of all tasks.
    pub completed: usize,
    pub total_tasks: usize,
    /// Latest task arrival (s).
    pub mission_duration_s: Option<f64>,
    /// Sum of the committed leg costs.
    pub total_cost: Option<f64>,
    /// When the last agent knew the team agreed (s).
    pub agreement_time_s: Option<f64>,
    /// Launch to last exit (s).
    pub wall_time_s: Option<f64>,
    /// The mission's verdict.
    pub ok: bool,
    /// `OK`, or `FAILED: <reason>`.
    pub result: String,
}

/// CSV header of [`to_csv`].
pub const COMPARE_CSV_HEADER: &str = "config,bids,tasks_done,total_tasks,mission_duration_s,total_cost,agreement_time_s,wall_time_s,ok,result";

/// The row of one run folder, given as `[LABEL=]DIR`; a folder without a
/// usable `summary.json` is a failed row saying why.
pub fn read_compare_run(arg: &str) -> CompareRow {
    let (label, dir) = match arg.split_once('=') {
        Some((l, d)) if !l.is_empty() && !l.contains('/') => (Some(l.to_string()), d),
        _ => (None, arg),
    };
    let path = PathBuf::from(dir).join("summary.json");
    let failed = |why: String| CompareRow {
        config: label.clone().unwrap_or_else(|| dir.to_string()),
        bids: "?".into(),
        completed: 0,
        total_tasks: 0,
        mission_duration_s: None,
        total_cost: None,
        agreement_time_s: None,
        wall_time_s: None,
        ok: false,
        result: format!("FAILED: {why}"),
    };
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) => return failed(format!("no {} ({e})", path.display())),
    };
    let s: Summary = match serde_json::from_str(&text) {
        Ok(s) => s,
        Err(e) => return failed(format!("unreadable {}: {e}", path.display())),
    };
    let bids = match s.bids {
        Some(scenario::Bids::Stgcs) => "stgcs",
        Some(scenario::Bids::StraightLine) => "straight-line",
        None => "?",
    };
    CompareRow {
        config: label.unwrap_or_else(|| s.mission.clone()),
        bids: bids.into(),
        completed: s.completed,
        total_tasks: s.total_tasks,
        mission_duration_s: Some(s.mission_duration),
        total_cost: Some(s.total_cost),
        agreement_time_s: s.agreement_time_s,
        wall_time_s: Some(s.wall_time_s),
        ok: s.ok,
        result: match s.reason() {
            None => "OK".into(),
            Some(r) => format!("FAILED: {r}"),
        },
    }
}

fn num(v: Option<f64>, digits: usize) -> String {
    v.map_or("-".into(), |x| format!("{x:.digits$}"))
}

fn cells(r: &CompareRow) -> Vec<String> {
    vec![
        r.config.clone(),
        r.bids.clone(),
        format!("{}/{}", r.completed, r.total_tasks),
        num(r.mission_duration_s, 2),
        num(r.total_cost, 1),
        num(r.agreement_time_s, 2),
        num(r.wall_time_s, 1),
        r.result.clone(),
    ]
}

const HEAD: [&str; 8] = [
    "config",
    "bids",
    "tasks done",
    "mission (s)",
    "total cost",
    "agreement (s)",
    "wall (s)",
    "RESULT",
];

/// Plain-text columns for the terminal.
pub fn render(rows: &[CompareRow]) -> String {
    columns(&HEAD, &rows.iter().map(cells).collect::<Vec<_>>())
}

/// The markdown table (README).
pub fn markdown(rows: &[CompareRow]) -> String {
    let mut o = String::new();
    let _ = writeln!(o, "| {} |", HEAD.join(" | "));
    let _ = writeln!(
        o,
        "|{}",
        ["---|", "---|", "---:|", "---:|", "---:|", "---:|", "---:|", "---|"].concat()
    );
    for r in rows {
        let c: Vec<String> = cells(r).iter().map(|c| c.replace('|', "\\|")).collect();
        let _ = writeln!(o, "| {} |", c.join(" | "));
    }
    o
}

/// The CSV text (header + one line per row, in the given order).
pub fn to_csv(rows: &[CompareRow]) -> String {
    let mut o = String::new();
    let _ = writeln!(o, "{COMPARE_CSV_HEADER}");
    let opt = |v: Option<f64>| v.map_or(String::new(), |x| format!("{x:.3}"));
    for r in rows {
        let _ = writeln!(
            o,
            "{},{},{},{},{},{},{},{},{},{}",
            csv_field(&r.config),
            csv_field(&r.bids),
            r.completed,
            r.total_tasks,
            opt(r.mission_duration_s),
            opt(r.total_cost),
            opt(r.agreement_time_s),
            opt(r.wall_time_s),
            r.ok,
            csv_field(&r.result)
        );
    }
    o
}

/// The configs in first-seen order, and the bid kinds likewise.
fn axes(rows: &[CompareRow]) -> (Vec<String>, Vec<String>) {
    let (mut configs, mut bids) = (Vec::<String>::new(), Vec::<String>::new());
    for r in rows {
        if !configs.contains(&r.config) {
            configs.push(r.config.clone());
        }
        if !bids.contains(&r.bids) {
            bids.push(r.bids.clone());
        }
    }
    (configs, bids)
}

/// Four panels of grouped bars (one group per config, one bar per bid
/// kind): tasks done, mission duration, total cost, agreement time. A
/// failed run's bar carries a red cross.
pub fn plot(rows: &[CompareRow], path: &Path, title: &str) -> Result<()> {
    let e = |m: String| ReportError::Plot {
        path: path.to_path_buf(),
        message: m,
    };
    if rows.is_empty() {
        return Err(e("no run to plot".into()));
    }
    let (configs, bids) = axes(rows);
    type Pick = fn(&CompareRow) -> Option<f64>;
    let panels: [(&str, Pick); 4] = [
        ("tasks done", |r| Some(r.completed as f64)),
        ("mission duration (s)", |r| r.mission_duration_s),
        ("total cost", |r| r.total_cost),
        ("agreement time (s)", |r| r.agreement_time_s),
    ];
    let root = SVGBackend::new(path, (1200, 800)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(x.to_string()))?;
    let root = (root.titled(title, ("sans-serif", 20))).map_err(|x| e(x.to_string()))?;
    let n = configs.len();
    let width = 0.8 / bids.len() as f64;
    for (area, (label, pick)) in root.split_evenly((2, 2)).iter().zip(panels) {
        let hi = rows.iter().filter_map(pick).fold(0.0, f64::max).max(1.0) * 1.15;
        let mut chart = ChartBuilder::on(area)
            .margin(12)
            .caption(label, ("sans-serif", 16))
            .x_label_area_size(35)
            .y_label_area_size(55)
            .build_cartesian_2d(-0.5..(n as f64 - 0.5), 0.0..hi)
            .map_err(|x| e(x.to_string()))?;
        let names = configs.clone();
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(n.max(2))
            .x_label_formatter(&move |x| {
                let k = x.round();
                match names.get(k as usize) {
                    Some(name) if (x - k).abs() < 1e-6 && k >= 0.0 => name.clone(),
                    _ => String::new(),
                }
            })
            .draw()
            .map_err(|x| e(x.to_string()))?;
        let mut crossed = false;
        for (b, kind) in bids.iter().enumerate() {
            let colour = crate::plot::agent_colour(b);
            let bars: Vec<(f64, f64)> = rows
                .iter()
                .filter(|r| &r.bids == kind)
                .filter_map(|r| {
                    let k = configs.iter().position(|c| *c == r.config)?;
                    Some((k as f64 - 0.4 + width * b as f64, pick(r)?))
                })
                .collect();
            chart
                .draw_series(bars.iter().map(|&(x, y)| {
                    Rectangle::new([(x, 0.0), (x + width * 0.92, y)], colour.filled())
                }))
                .map_err(|x| e(x.to_string()))?
                .label(format!("{kind} bids"))
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 14, y + 5)], colour.filled())
                });
            let failed: Vec<(f64, f64)> = rows
                .iter()
                .filter(|r| &r.bids == kind && !r.ok)
                .filter_map(|r| {
                    let k = configs.iter().position(|c| *c == r.config)?;
                    let x = k as f64 - 0.4 + width * (b as f64 + 0.46);
                    Some((x, pick(r).unwrap_or(0.0) + hi * 0.03))
                })
                .collect();
            // One legend entry for the crosses, with the first kind that has any.
            if !crossed && !failed.is_empty() {
                crossed = true;
                crate::plot::failures(&mut chart, failed, "run FAILED").map_err(e)?;
            } else {
                chart
                    .draw_series(
                        failed
                            .into_iter()
                            .map(|p| Cross::new(p, 6, RED.stroke_width(2))),
                    )
                    .map_err(|x| e(x.to_string()))?;
            }
        }
        crate::plot::legend(&mut chart, SeriesLabelPosition::UpperRight).map_err(e)?;
    }
    root.present().map_err(|x| e(x.to_string()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(config: &str, bids: &str, done: usize, ok: bool) -> CompareRow {
        CompareRow {
            config: config.into(),
            bids: bids.into(),
            completed: done,
            total_tasks: 3,
            mission_duration_s: Some(20.0 + done as f64),
            total_cost: Some(100.0 * done as f64),
            agreement_time_s: Some(1.5),
            wall_time_s: Some(9.0),
            ok,
            result: if ok {
                "OK".into()
            } else {
                "FAILED: x, y".into()
            },
        }
    }

    #[test]
    fn table_csv_and_plot() {
        let rows = vec![
            row("exp2", "stgcs", 3, true),
            row("exp2", "straight-line", 2, false),
            row("city", "stgcs", 1, true),
        ];
        let csv = to_csv(&rows);
        assert_eq!(csv.lines().count(), 4);
        assert!(
            csv.lines()
                .nth(2)
                .unwrap()
                .ends_with("false,\"FAILED: x, y\""),
            "{csv}"
        );
        let md = markdown(&rows);
        assert!(
            md.contains(
                "| exp2 | straight-line | 2/3 | 22.00 | 200.0 | 1.50 | 9.0 | FAILED: x, y |"
            ),
            "{md}"
        );
        assert_eq!(axes(&rows).0, vec!["exp2", "city"]);
        let dir = std::env::temp_dir().join(format!("report-compare-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let svg = dir.join("compare.svg");
        plot(&rows, &svg, "bids").unwrap();
        let text = std::fs::read_to_string(&svg).unwrap();
        assert!(text.contains("straight-line bids") && text.contains("exp2"));
        // A folder without a summary is a failed row, labelled.
        let r = read_compare_run(&format!("w={}", dir.display()));
        assert!(!r.ok && r.config == "w" && r.result.starts_with("FAILED: no "));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
