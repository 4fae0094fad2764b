//! The table a person reads after a run: a header, the agents, their
//! planning figures, the tasks, the totals and the verdict.

use crate::summary::{Outcome, Summary, TaskSummary};
use std::fmt::Write;

fn pad(s: &str, w: usize) -> String {
    let n = s.chars().count();
    if n >= w {
        s.to_string()
    } else {
        format!("{s}{}", " ".repeat(w - n))
    }
}

pub(crate) fn yes(b: bool) -> &'static str {
    if b {
        "yes"
    } else {
        "NO"
    }
}

/// ` (P % pruned)`, or nothing without candidates.
fn percent(part: u64, whole: u64) -> String {
    if whole == 0 {
        String::new()
    } else {
        format!(" ({:.0} % pruned)", 100.0 * part as f64 / whole as f64)
    }
}

/// `v` formatted, or `-` when unknown.
fn or_dash(v: Option<f64>, f: impl Fn(f64) -> String) -> String {
    v.map_or("-".into(), f)
}

/// Left-aligned columns two spaces apart, trailing blanks trimmed.
pub(crate) fn columns(head: &[&str], rows: &[Vec<String>]) -> String {
    let w: Vec<usize> = (0..head.len())
        .map(|k| {
            rows.iter()
                .map(|r| r[k].chars().count())
                .chain([head[k].chars().count()])
                .max()
                .unwrap_or(0)
        })
        .collect();
    let mut o = String::new();
    let heads: Vec<String> = head.iter().map(|h| h.to_string()).collect();
    for r in std::iter::once(&heads).chain(rows) {
        let cells: Vec<String> = r.iter().zip(&w).map(|(c, &w)| pad(c, w)).collect();
        let _ = writeln!(o, "{}", cells.join("  ").trim_end());
    }
    o
}

/// Renders the summary as plain text (agents, tasks, totals, verdict).
pub fn render(s: &Summary) -> String {
    let mut o = String::new();
    header(&mut o, s);
    agents(&mut o, s);
    planning(&mut o, s);
    tasks(&mut o, s);
    totals(&mut o, s);
    verdict(&mut o, s);
    o
}

/// `<id> <name>`, or `agent <id>` for an id the summary does not list.
fn agent_name(s: &Summary, id: usize) -> String {
    (s.agents.iter())
        .find(|a| a.id == id)
        .map_or(format!("agent {id}"), |a| format!("{id} {}", a.name))
}

/// What ran and how: the mission line, an insecure or unknown transport,
/// and a task in two paths, said before anything that looks like a plan.
fn header(o: &mut String, s: &Summary) {
    let netem = s.netem_spec.clone().unwrap_or_else(|| {
        let n = &s.netem;
        if *n == scenario::NetemConfig::default() {
            "perfect links".into()
        } else {
            format!(
                "delay {} ms, jitter {} ms, loss {}, dup {}, {} partition(s)",
                n.delay_ms,
                n.jitter_ms,
                n.loss,
                n.duplicate,
                n.partitions.len()
            )
        }
    });
    let _ = writeln!(
        o,
        "Mission {} ({}), {} agents, {} tasks, seed {}, netem: {}",
        s.mission,
        s.config,
        s.agents.len(),
        s.total_tasks,
        s.seed,
        netem
    );
    if !s.insecure_agents.is_empty() {
        let _ = writeln!(
            o,
            "INSECURE: plain TCP, no authentication (--insecure; agents {:?})",
            s.insecure_agents
        );
    }
    if !s.transport_unknown.is_empty() {
        let _ = writeln!(
            o,
            "transport not recorded by agents {:?} (results from before TLS)",
            s.transport_unknown
        );
    }
    for d in &s.double_assigned {
        let names: Vec<String> = d.agents.iter().map(|&a| agent_name(s, a)).collect();
        let _ = writeln!(
            o,
            "NOT A VALID PLAN: task `{}` is in the paths of {}",
            d.task,
            names.join(" and ")
        );
    }
    let _ = writeln!(o);
}

/// One row per agent: status, bundle, path with arrivals, finish time.
fn agents(o: &mut String, s: &Summary) {
    let rows: Vec<Vec<String>> = s
        .agents
        .iter()
        .map(|a| {
            let path = if a.path.is_empty() {
                "-".to_string()
            } else {
                a.path
                    .iter()
                    .zip(&a.arrivals)
                    .map(|(t, at)| format!("{t} @ {at:.2} s"))
                    .collect::<Vec<_>>()
                    .join(" -> ")
            };
            let status = match (a.status, a.exit_code) {
                (Outcome::Killed, _) => "KILLED".to_string(),
                (st, Some(c)) if c != 0 => format!("{} (exit {c})", st.as_str()),
                (st, _) => st.as_str().to_string(),
            };
            let finish = if a.path.is_empty() {
                "-".into()
            } else {
                format!("{:.2}", a.finish_time)
            };
            let bundle = if a.bundle.is_empty() {
                "-".into()
            } else {
                a.bundle.join(", ")
            };
            vec![format!("{} {}", a.id, a.name), status, bundle, path, finish]
        })
        .collect();
    let head = ["agent", "status", "bundle", "path (arrival)", "finish s"];
    o.push_str(&columns(&head, &rows));
    let _ = writeln!(o);
}

/// Per-agent planning figures: when its first bids were out, and what
/// bundle building cost it (candidates, how many solved or pruned, leg
/// solves and cache hits of the committed state's scorer).
fn planning(o: &mut String, s: &Summary) {
    let opt = |v: Option<f64>| or_dash(v, |x| format!("{x:.2}"));
    let rows: Vec<Vec<String>> = s
        .agents
        .iter()
        .map(|a| {
            let c = &a.counters;
            vec![
                format!("{} {}", a.id, a.name),
                opt(a.first_bundle_s),
                opt(a.agreed_after_s),
                format!(
                    "{} ({} stale) / {}",
                    c.builds, c.builds_adopted_stale, c.builds_abandoned
                ),
                c.bid_candidates.to_string(),
                c.bid_solved.to_string(),
                c.bid_pruned.to_string(),
                c.gcs_solves.to_string(),
                c.cache_hits.to_string(),
                c.messages_sent.to_string(),
            ]
        })
        .collect();
    let head = [
        "agent",
        "first bids s",
        "agreed s",
        "builds used (stale) / abandoned",
        "candidates",
        "solved",
        "pruned",
        "leg solves",
        "cache hits",
        "sent",
    ];
    o.push_str(&columns(&head, &rows));
    let _ = writeln!(o);
}

/// One row per task: its winner (or the agents that all hold it), the
/// arrival and the bid.
fn tasks(o: &mut String, s: &Summary) {
    let winner_of = |t: &TaskSummary| -> String {
        match s.double_assigned.iter().find(|d| d.task == t.name) {
            Some(d) => {
                let names: Vec<String> = d.agents.iter().map(|&a| agent_name(s, a)).collect();
                format!("CONFLICT: {}", names.join(" + "))
            }
            None => t.winner_name.clone().unwrap_or_else(|| "-".into()),
        }
    };
    let name_of =
        |t: &TaskSummary| format!("{}{}", t.name, if t.moving { " (moving)" } else { "" });
    let width = |f: &dyn Fn(&TaskSummary) -> String, head: &str| {
        (s.tasks.iter())
            .map(|t| f(t).chars().count())
            .chain([head.len()])
            .max()
            .unwrap_or(0)
    };
    let (tw, ww) = (width(&name_of, "task"), width(&winner_of, "winner"));
    let _ = writeln!(
        o,
        "{}  {}  arrival s  bid",
        pad("task", tw),
        pad("winner", ww)
    );
    // The arrival column keeps the header's width: the bid follows it.
    for t in &s.tasks {
        let _ = writeln!(
            o,
            "{}  {}  {}  {}",
            pad(&name_of(t), tw),
            pad(&winner_of(t), ww),
            pad(&or_dash(t.arrival, |a| format!("{a:.2}")), 9),
            or_dash(t.bid, |b| format!("{b:.3}"))
        );
    }
    let _ = writeln!(o);
}

/// The run's times and the team's counters.
fn totals(o: &mut String, s: &Summary) {
    let secs = |v: Option<f64>| or_dash(v, |c| format!("{c:.2} s"));
    let _ = writeln!(
        o,
        "tasks {}/{}   mission duration {:.2} s   convergence {} (agreement known {})   wall {:.1} s",
        s.completed,
        s.total_tasks,
        s.mission_duration,
        secs(s.convergence_time_s),
        secs(s.agreement_time_s),
        s.wall_time_s
    );
    let _ = writeln!(
        o,
        "first bids by {}   largest gap between an agent's publications {}",
        secs(s.first_bundle_time_s),
        or_dash(s.max_publish_gap_ms, |c| format!("{c:.0} ms"))
    );
    let c = &s.counters;
    let _ = writeln!(
        o,
        "messages sent {}  received {}  rejected {}  netem dropped {}   GCS solves {}  cache hits {}",
        c.messages_sent,
        c.messages_received,
        c.messages_rejected,
        c.netem_dropped,
        c.gcs_solves,
        c.cache_hits
    );
    let _ = writeln!(
        o,
        "bundle building: {} builds, candidates {}, solved {}, pruned {}{}",
        c.builds,
        c.bid_candidates,
        c.bid_solved,
        c.bid_pruned,
        percent(c.bid_pruned, c.bid_candidates)
    );
}

/// The checks, the closest approach, the notes and problems, and the result.
fn verdict(o: &mut String, s: &Summary) {
    let (ok, v) = (s.verification.ok, &s.verification.checks);
    let _ = writeln!(
        o,
        "agreed {}  conflict-free {}  complete {}  verified {} ({} trajectories: collisions {}, speed {}, bounds {}, rendezvous {}, bids = commits {}; min clearance {}, max speed {:.2} m/s)",
        yes(s.agreed),
        yes(s.conflict_free),
        yes(s.complete),
        yes(ok),
        s.verification.trajectories,
        if v.collision_free { "none" } else { "FOUND" },
        if v.speed_ok { "ok" } else { "EXCEEDED" },
        if v.in_bounds && v.horizon_ok { "ok" } else { "OUT" },
        if v.rendezvous_ok { "met" } else { "MISSED" },
        yes(v.bids_match),
        or_dash(v.min_clearance_m, |c| format!("{c:.2} m")),
        v.max_speed_seen
    );
    if let Some(sep) = &s.separation {
        let pairs = s.separation_violations.len();
        let _ = writeln!(
            o,
            "min inter-agent separation {:.2} m (agents {} and {} at t = {:.2} s; need {:.2} m = radii + margin; clearance {:+.2} m) separated {}{}",
            sep.min_distance_m,
            sep.agents[0],
            sep.agents[1],
            sep.time_s,
            sep.required_m,
            sep.clearance_m,
            yes(s.verification.separated),
            if pairs > 0 { format!(" ({pairs} pairs too close)") } else { String::new() }
        );
    }
    for n in &s.notes {
        let _ = writeln!(o, "note: {n}");
    }
    for p in s.problems.iter().skip(1) {
        let _ = writeln!(o, "problem: {p}");
    }
    match s.reason() {
        None => {
            let _ = writeln!(o, "RESULT: OK");
        }
        Some(r) => {
            let _ = writeln!(o, "RESULT: FAILED: {r}");
        }
    }
}
