//! The table a person reads after a run.

use crate::summary::{Outcome, Summary};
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

/// Per-agent planning figures: when its first bids were out, and what
/// bundle building cost it (candidates, how many solved or pruned, leg
/// solves and cache hits of the committed state's scorer).
fn planning(o: &mut String, s: &Summary) {
    let opt = |v: Option<f64>| v.map_or("-".into(), |x| format!("{x:.2}"));
    let rows: Vec<Vec<String>> = s
        .agents
        .iter()
        .map(|a| {
            vec![
                format!("{} {}", a.id, a.name),
                opt(a.first_bundle_s),
                opt(a.agreed_after_s),
                format!(
                    "{} ({} stale) / {}",
                    a.builds, a.builds_adopted_stale, a.builds_abandoned
                ),
                a.bid_candidates.to_string(),
                a.bid_solved.to_string(),
                a.bid_pruned.to_string(),
                a.gcs_solves.to_string(),
                a.cache_hits.to_string(),
                a.messages_sent.to_string(),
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

/// Renders the summary as plain text (agents, tasks, totals, verdict).
pub fn render(s: &Summary) -> String {
    let mut o = String::new();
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
    let agent_name = |id: usize| {
        s.agents
            .iter()
            .find(|a| a.id == id)
            .map_or(format!("agent {id}"), |a| format!("{id} {}", a.name))
    };
    // A task in two paths: say so before anything that looks like a plan.
    for d in &s.double_assigned {
        let _ = writeln!(
            o,
            "NOT A VALID PLAN: task `{}` is in the paths of {}",
            d.task,
            d.agents
                .iter()
                .map(|&a| agent_name(a))
                .collect::<Vec<_>>()
                .join(" and ")
        );
    }
    let _ = writeln!(o);

    // Agents.
    let rows: Vec<[String; 5]> = s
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
            [
                format!("{} {}", a.id, a.name),
                status,
                if a.bundle.is_empty() {
                    "-".into()
                } else {
                    a.bundle.join(", ")
                },
                path,
                finish,
            ]
        })
        .collect();
    let head = ["agent", "status", "bundle", "path (arrival)", "finish s"];
    let w: Vec<usize> = (0..5)
        .map(|k| {
            rows.iter()
                .map(|r| r[k].chars().count())
                .chain([head[k].len()])
                .max()
                .unwrap_or(0)
        })
        .collect();
    let line = |cells: [&str; 5]| -> String {
        let mut l = String::new();
        for k in 0..5 {
            l.push_str(&pad(cells[k], w[k]));
            if k < 4 {
                l.push_str("  ");
            }
        }
        l.trim_end().to_string()
    };
    let _ = writeln!(o, "{}", line(head));
    for r in &rows {
        let _ = writeln!(o, "{}", line([&r[0], &r[1], &r[2], &r[3], &r[4]]));
    }
    let _ = writeln!(o);

    planning(&mut o, s);

    // Tasks.
    let tw = s
        .tasks
        .iter()
        .map(|t| t.name.chars().count() + if t.moving { 9 } else { 0 })
        .max()
        .unwrap_or(4)
        .max(4);
    let winner_of = |t: &crate::summary::TaskSummary| -> String {
        match s.double_assigned.iter().find(|d| d.task == t.name) {
            Some(d) => format!(
                "CONFLICT: {}",
                d.agents
                    .iter()
                    .map(|&a| agent_name(a))
                    .collect::<Vec<_>>()
                    .join(" + ")
            ),
            None => t.winner_name.clone().unwrap_or_else(|| "-".into()),
        }
    };
    let ww = s
        .tasks
        .iter()
        .map(|t| winner_of(t).chars().count())
        .max()
        .unwrap_or(6)
        .max(6);
    let _ = writeln!(
        o,
        "{}  {}  arrival s  bid",
        pad("task", tw),
        pad("winner", ww)
    );
    for t in &s.tasks {
        let _ = writeln!(
            o,
            "{}  {}  {}  {}",
            pad(
                &format!("{}{}", t.name, if t.moving { " (moving)" } else { "" }),
                tw
            ),
            pad(&winner_of(t), ww),
            pad(&t.arrival.map_or("-".into(), |a| format!("{a:.2}")), 9),
            t.bid.map_or("-".into(), |b| format!("{b:.3}"))
        );
    }
    let _ = writeln!(o);

    // Totals.
    let _ = writeln!(
        o,
        "tasks {}/{}   mission duration {:.2} s   convergence {} (agreement known {})   wall {:.1} s",
        s.completed,
        s.total_tasks,
        s.mission_duration,
        s.convergence_time_s.map_or("-".into(), |c| format!("{c:.2} s")),
        s.agreement_time_s.map_or("-".into(), |c| format!("{c:.2} s")),
        s.wall_time_s
    );
    let _ = writeln!(
        o,
        "first bids by {}   largest gap between an agent's publications {}",
        s.first_bundle_time_s
            .map_or("-".into(), |c| format!("{c:.2} s")),
        s.max_publish_gap_ms
            .map_or("-".into(), |c| format!("{c:.0} ms"))
    );
    let _ = writeln!(
        o,
        "messages sent {}  received {}  rejected {}  netem dropped {}   GCS solves {}  cache hits {}",
        s.messages_sent,
        s.messages_received,
        s.messages_rejected,
        s.netem_dropped,
        s.gcs_solves,
        s.cache_hits
    );
    let _ = writeln!(
        o,
        "bundle building: {} builds, candidates {}, solved {}, pruned {}{}",
        s.builds,
        s.bid_candidates,
        s.bid_solved,
        s.bid_pruned,
        percent(s.bid_pruned, s.bid_candidates)
    );
    let v = &s.verification;
    let _ = writeln!(
        o,
        "agreed {}  conflict-free {}  complete {}  verified {} ({} trajectories: collisions {}, speed {}, bounds {}, rendezvous {}, bids = commits {}; min clearance {}, max speed {:.2} m/s)",
        yes(s.agreed),
        yes(s.conflict_free),
        yes(s.complete),
        yes(v.ok),
        v.trajectories,
        if v.collision_free { "none" } else { "FOUND" },
        if v.speed_ok { "ok" } else { "EXCEEDED" },
        if v.in_bounds && v.horizon_ok { "ok" } else { "OUT" },
        if v.rendezvous_ok { "met" } else { "MISSED" },
        yes(v.bids_match),
        v.min_clearance_m.map_or("-".into(), |c| format!("{c:.2} m")),
        v.max_speed_seen
    );
    if let Some(sep) = &s.separation {
        let _ = writeln!(
            o,
            "min inter-agent separation {:.2} m (agents {} and {} at t = {:.2} s; radii sum {:.2} m)",
            sep.min_distance_m, sep.agents[0], sep.agents[1], sep.time_s, sep.required_m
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
    o
}
