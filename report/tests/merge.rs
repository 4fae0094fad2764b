//! The merge logic on hand-written agent results: agreement, conflicts,
//! kills, missing and bad files, verification of real (straight-line)
//! trajectories, separation, the table, pictures and the CLI's errors.

use cbba_results::{
    AgentResult, AgentStatus, Counters, DeclineReason, DeclinedTask, LegResult, TaskView,
};
use report::{AgentFile, Outcome, RunInfo, Summary};
use scenario::Scenario;
use std::path::PathBuf;

/// Three agents, two static tasks and a moving one, a tower and a truck.
fn scenario_toml() -> String {
    testkit::ScenarioToml::new("fixture", 60.0)
        .seed(7)
        .world([0.0; 3], [200.0, 200.0, 50.0])
        .building("tower", [90.0, 90.0, 0.0], [110.0, 110.0, 40.0])
        .moving_obstacle("truck", [0.0, 180.0, 0.0], [10.0, 190.0, 5.0])
        .velocity([5.0, 0.0, 0.0])
        .agent("a0", [10.0, 10.0, 10.0])
        .agent("a1", [190.0, 10.0, 10.0])
        .agent("a2", [10.0, 150.0, 10.0])
        .task("T0", [40.0, 10.0, 10.0], 100.0)
        .task("T1", [190.0, 40.0, 10.0], 100.0)
        .task("Mover", [10.0, 100.0, 10.0], 100.0)
        .velocity([1.0, 0.0, 0.0])
        .window([0.0, 50.0])
        .to_string()
}

fn scenario() -> Scenario {
    Scenario::from_toml(&scenario_toml(), "fixture.toml").expect("fixture scenario")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("cbba-report-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A straight leg from `from` (at time `t0`) to task `task` at 80 % of the
/// speed limit; returns the leg and its arrival.
fn straight_leg(s: &Scenario, from: [f64; 3], t0: f64, task: &str) -> LegResult {
    let j = s.task_index(task).unwrap();
    let t = &s.tasks[j];
    let v = 0.8 * s.agents[0].max_speed;
    // Meet p + u τ: solve |p + u τ - from| = v (τ - t0) by fixed point.
    let mut tau = t0;
    for _ in 0..200 {
        let p = t.position_at(tau);
        let d =
            ((p[0] - from[0]).powi(2) + (p[1] - from[1]).powi(2) + (p[2] - from[2]).powi(2)).sqrt();
        tau = t0 + d / v;
    }
    let p = t.position_at(tau);
    LegResult {
        task: task.into(),
        depart: t0,
        arrival: tau,
        bid_arrival: tau,
        cost: tau - t0,
        lower_bound: Some(tau - t0),
        control_points: vec![vec![
            [from[0], from[1], from[2], t0],
            [p[0], p[1], p[2], tau],
        ]],
    }
}

/// Agent `id` with `path`, all agents agreeing on `winners`.
fn result(s: &Scenario, id: usize, path: &[&str], winners: &[Option<usize>]) -> AgentResult {
    let mut legs = Vec::new();
    let (mut pos, mut t) = (s.agents[id].start, 0.0);
    for task in path {
        let leg = straight_leg(s, pos, t, task);
        let last = *leg.control_points[0].last().unwrap();
        pos = [last[0], last[1], last[2]];
        t = leg.arrival;
        legs.push(leg);
    }
    AgentResult {
        id,
        name: s.agents[id].name.clone(),
        mission: s.mission.name.clone(),
        mission_hash: format!("{:016x}", s.mission_hash()),
        status: AgentStatus::Done,
        bundle: path.iter().map(|p| p.to_string()).collect(),
        path: path.iter().map(|p| p.to_string()).collect(),
        arrivals: legs.iter().map(|l| l.arrival).collect(),
        finish_time: t,
        legs,
        tasks: s
            .tasks
            .iter()
            .zip(winners)
            .map(|(task, w)| TaskView {
                task: task.name.clone(),
                winner: *w,
                bid: if w.is_some() { 50.0 } else { 0.0 },
            })
            .collect(),
        digest: format!(
            "{:016x}",
            winners
                .iter()
                .map(|w| w.map_or(9, |x| x as u64 + 1))
                .fold(0, |a, b| a * 16 + b)
        ),
        dead: vec![],
        restarted: vec![],
        unreachable: vec![],
        counters: Counters {
            messages_sent: 10 + id as u64,
            messages_received: 20,
            netem_dropped: 1,
            gcs_solves: 3,
            cache_hits: 4,
            ..Counters::default()
        },
        converged_after_s: 1.0 + id as f64,
        first_bundle_s: Some(0.5 + id as f64 / 10.0),
        agreed_after_s: Some(2.0 + id as f64 / 4.0),
        max_publish_gap_ms: 100.0 + id as f64,
        wall_time_s: 5.0,
        transport: Some(cbba_results::TransportKind::Tls),
        incarnation: format!("1765000000000-{id:016x}"),
        duplicate_id: None,
        config_mismatch: None,
        longest_stall_s: 0.1,
        released_after_stall: false,
        declined: vec![],
        bundle_changes: vec![],
    }
}

const WINNERS: [Option<usize>; 3] = [Some(0), Some(1), Some(2)];

fn good(s: &Scenario) -> Vec<AgentResult> {
    vec![
        result(s, 0, &["T0"], &WINNERS),
        result(s, 1, &["T1"], &WINNERS),
        result(s, 2, &["Mover"], &WINNERS),
    ]
}

fn loaded(rs: Vec<AgentResult>) -> Vec<AgentFile> {
    rs.into_iter()
        .map(|r| AgentFile::Loaded(Box::new(r)))
        .collect()
}

fn summarize(s: &Scenario, files: &[AgentFile], info: &RunInfo) -> Summary {
    report::summarize(s, files, info).expect("summary")
}

#[test]
fn agreeing_run_is_ok_and_verified() {
    let s = scenario();
    let sum = summarize(&s, &loaded(good(&s)), &RunInfo::default());
    assert!(sum.ok, "{:?}", sum.problems);
    assert!(sum.agreed && sum.conflict_free && sum.complete && sum.verification.ok);
    assert_eq!((sum.completed, sum.total_tasks), (3, 3));
    assert_eq!(sum.verification.trajectories, 3);
    assert!(sum.verification.checks.max_speed_seen <= 8.0 + 1e-6);
    assert!(sum.verification.checks.min_clearance_m.unwrap() > 0.5);
    let latest = sum
        .tasks
        .iter()
        .filter_map(|t| t.arrival)
        .fold(0.0, f64::max);
    assert_eq!(sum.mission_duration, latest);
    assert_eq!(sum.tasks[2].winner, Some(2));
    assert!(sum.tasks[2].moving);
    assert_eq!(sum.counters.messages_sent, 10 + 11 + 12);
    assert_eq!(sum.convergence_time_s, Some(3.0));
    assert!(sum.reason().is_none());
    let sep = sum.separation.clone().expect("three agents");
    assert!(sep.ok && sep.min_distance_m > 1.0);
    // summary.json round-trips with the docs/DESIGN.md §8 field names.
    let v = serde_json::to_value(&sum).unwrap();
    for k in [
        "mission",
        "agents",
        "tasks",
        "completed",
        "total_tasks",
        "mission_duration",
        "agreed",
        "conflict_free",
        "verification",
        "wall_time_s",
    ] {
        assert!(v.get(k).is_some(), "missing {k}");
    }
    for k in [
        "id",
        "name",
        "bundle",
        "path",
        "arrivals",
        "finish_time",
        "messages_sent",
        "messages_received",
        "netem_dropped",
        "gcs_solves",
        "cache_hits",
        "converged_after_s",
        "status",
    ] {
        assert!(v["agents"][0].get(k).is_some(), "agents[].{k} missing");
    }
    for k in [
        "collision_free",
        "speed_ok",
        "rendezvous_ok",
        "min_clearance_m",
    ] {
        assert!(
            v["verification"].get(k).is_some(),
            "verification.{k} missing"
        );
    }
    assert_eq!(v["agents"][0]["status"], "done");
    let back: Summary = serde_json::from_value(v).unwrap();
    assert_eq!(back, sum);
}

#[test]
fn different_digests_are_a_disagreement() {
    let s = scenario();
    let mut rs = good(&s);
    rs[1].digest = "00000000deadbeef".into();
    let sum = summarize(&s, &loaded(rs), &RunInfo::default());
    assert!(!sum.agreed && !sum.ok);
    assert!(
        sum.reason().unwrap().contains("disagreement"),
        "{:?}",
        sum.reason()
    );
}

#[test]
fn equal_digests_with_different_views_are_a_disagreement() {
    let s = scenario();
    let mut rs = good(&s);
    rs[2].tasks[0].bid = 51.0;
    let sum = summarize(&s, &loaded(rs), &RunInfo::default());
    assert!(!sum.agreed);
    assert!(sum
        .problems
        .iter()
        .any(|p| p.contains("different task views")));
}

#[test]
fn a_task_in_two_paths_is_a_conflict() {
    let s = scenario();
    let w = [Some(0), Some(1), Some(2)];
    let rs = vec![
        result(&s, 0, &["T0"], &w),
        result(&s, 1, &["T1", "T0"], &w),
        result(&s, 2, &["Mover"], &w),
    ];
    let sum = summarize(&s, &loaded(rs), &RunInfo::default());
    assert!(!sum.conflict_free && !sum.ok);
    assert!(
        sum.problems
            .iter()
            .any(|p| p.contains("`T0` in the paths of agents 0 and 1")),
        "{:?}",
        sum.problems
    );
    assert!(sum
        .problems
        .iter()
        .any(|p| p.contains("agreed winner is agent 0")));
}

#[test]
fn a_won_task_missing_from_the_path_is_a_conflict() {
    let s = scenario();
    let rs = vec![
        result(&s, 0, &[], &WINNERS),
        result(&s, 1, &["T1"], &WINNERS),
        result(&s, 2, &["Mover"], &WINNERS),
    ];
    let sum = summarize(&s, &loaded(rs), &RunInfo::default());
    assert!(!sum.conflict_free);
    assert!(sum
        .problems
        .iter()
        .any(|p| p.contains("agent 0 won `T0` but it is not in its path")));
}

#[test]
fn over_capacity_is_a_conflict() {
    let s = scenario();
    let w = [Some(0), Some(0), Some(0)];
    let rs = vec![
        result(&s, 0, &["T0", "T1", "Mover"], &w),
        result(&s, 1, &[], &w),
        result(&s, 2, &[], &w),
    ];
    let sum = summarize(&s, &loaded(rs), &RunInfo::default());
    assert!(!sum.conflict_free);
    assert!(sum.problems.iter().any(|p| p.contains("capacity 2")));
}

#[test]
fn killed_agent_is_marked_and_its_task_reassigned() {
    let s = scenario();
    let w = [Some(0), Some(1), Some(0)];
    let files = vec![
        AgentFile::Loaded(Box::new(result(&s, 0, &["T0", "Mover"], &w))),
        AgentFile::Loaded(Box::new(result(&s, 1, &["T1"], &w))),
        AgentFile::Missing(PathBuf::from("agent-2.json")),
    ];
    let info = RunInfo {
        killed: [2].into(),
        ..RunInfo::default()
    };
    let sum = summarize(&s, &files, &info);
    assert!(sum.ok, "{:?}", sum.problems);
    assert_eq!(sum.agents[2].status, Outcome::Killed);
    assert_eq!(sum.killed, vec![2]);
    assert_eq!(sum.tasks[2].winner, Some(0));
    assert_eq!(sum.completed, 3);
    let v = serde_json::to_value(&sum).unwrap();
    assert_eq!(v["agents"][2]["status"], "killed");
}

#[test]
fn a_task_still_held_by_a_killed_agent_is_incomplete() {
    let s = scenario();
    let files = vec![
        AgentFile::Loaded(Box::new(result(&s, 0, &["T0"], &WINNERS))),
        AgentFile::Loaded(Box::new(result(&s, 1, &["T1"], &WINNERS))),
        AgentFile::Missing(PathBuf::from("agent-2.json")),
    ];
    let info = RunInfo {
        killed: [2].into(),
        ..RunInfo::default()
    };
    let sum = summarize(&s, &files, &info);
    assert!(!sum.complete && !sum.ok);
    assert!(sum
        .reason()
        .unwrap()
        .contains("still assigned to killed agent 2"));
}

#[test]
fn unassigned_task_fails_only_with_spare_capacity() {
    let s = scenario();
    let w = [Some(0), Some(1), None];
    let rs = vec![
        result(&s, 0, &["T0"], &w),
        result(&s, 1, &["T1"], &w),
        result(&s, 2, &[], &w),
    ];
    let sum = summarize(&s, &loaded(rs), &RunInfo::default());
    assert!(!sum.complete);
    assert!(sum.reason().unwrap().contains("Mover unassigned"));

    // Two survivors, both full (capacity 1): a shortfall is only a note.
    let text = scenario_toml().replace("capacity = 2", "capacity = 1");
    let s1 = Scenario::from_toml(&text, "fixture.toml").unwrap();
    let w1 = [Some(0), Some(1), None];
    let files = vec![
        AgentFile::Loaded(Box::new(result(&s1, 0, &["T0"], &w1))),
        AgentFile::Loaded(Box::new(result(&s1, 1, &["T1"], &w1))),
        AgentFile::Missing(PathBuf::from("x")),
    ];
    let info = RunInfo {
        killed: [2].into(),
        ..RunInfo::default()
    };
    let sum = summarize(&s1, &files, &info);
    assert!(sum.complete && sum.ok, "{:?}", sum.problems);
    assert!(sum.notes.iter().any(|n| n.contains("capacity-limited")));
}

/// Killing the hub of a star leaves the other two unable to hear each
/// other: the report says the topology was cut, and into which parts; a
/// leaf's kill cuts nothing.
#[test]
fn a_kill_that_cuts_the_topology_is_named() {
    let text = scenario_toml() + "\n[comms]\ntopology = \"star\"\n";
    let s = Scenario::from_toml(&text, "fixture.toml").unwrap();
    let w = [Some(1), Some(2), None];
    let files = |dead: usize| -> Vec<AgentFile> {
        (0..3)
            .map(|i| match i {
                _ if i == dead => AgentFile::Missing(PathBuf::from("x")),
                1 => AgentFile::Loaded(Box::new(result(&s, 1, &["T0"], &w))),
                _ => AgentFile::Loaded(Box::new(result(&s, i, &["T1"], &w))),
            })
            .collect()
    };
    let info = |k: usize| RunInfo {
        killed: [k].into(),
        ..RunInfo::default()
    };
    let sum = summarize(&s, &files(0), &info(0));
    let cut = sum.notes.iter().find(|n| n.contains("topology cut"));
    assert!(
        cut.is_some_and(|n| n.contains("agent(s) 0")
            && n.contains("star")
            && n.contains("{1} | {2}")),
        "{:?}",
        sum.notes
    );
    let sum = summarize(&s, &files(2), &info(2));
    assert!(
        !sum.notes.iter().any(|n| n.contains("topology cut")),
        "{:?}",
        sum.notes
    );
}

/// A task left over with room to spare passes only when every survivor
/// with room says it has no feasible (or profitable) insertion for it.
#[test]
fn an_unassigned_task_every_survivor_with_room_declined_passes() {
    let s = scenario();
    let w = [Some(0), Some(1), None];
    let declined = |r: &mut AgentResult| {
        r.declined.push(DeclinedTask {
            task: "Mover".into(),
            reason: DeclineReason::NoFeasibleInsertion,
        })
    };
    let mut rs = vec![
        result(&s, 0, &["T0"], &w),
        result(&s, 1, &["T1"], &w),
        result(&s, 2, &[], &w),
    ];
    // Agents 0 and 1 decline it, agent 2 (also with room) does not.
    declined(&mut rs[0]);
    declined(&mut rs[1]);
    let sum = summarize(&s, &loaded(rs.clone()), &RunInfo::default());
    assert!(!sum.complete);
    assert!(sum.reason().unwrap().contains("Mover unassigned"));
    declined(&mut rs[2]);
    let sum = summarize(&s, &loaded(rs), &RunInfo::default());
    assert!(sum.complete && sum.ok, "{:?}", sum.problems);
    let note = sum.notes.iter().find(|n| n.contains("declined")).unwrap();
    assert!(
        note.contains("Mover") && note.contains("agents 0, 1, 2"),
        "{note}"
    );
}

#[test]
fn missing_and_bad_files_are_named() {
    let s = scenario();
    let dir = tmp("missing");
    let rs = good(&s);
    std::fs::write(
        dir.join("agent-0.json"),
        serde_json::to_vec(&rs[0]).unwrap(),
    )
    .unwrap();
    std::fs::write(dir.join("agent-1.json"), b"{ not json").unwrap();
    let info = RunInfo {
        exit_codes: [(2, 3)].into(),
        ..RunInfo::default()
    };
    let sum = report::summarize_dir(&s, &dir, &info).unwrap();
    assert!(!sum.ok);
    assert_eq!(sum.agents[1].status, Outcome::Unreadable);
    assert_eq!(sum.agents[2].status, Outcome::Missing);
    assert_eq!(sum.agents[2].exit_code, Some(3));
    let reason = sum.reason().unwrap();
    assert!(
        reason.contains("agent-1.json") && reason.contains("not an agent result"),
        "{reason}"
    );
    let p2 = sum
        .problems
        .iter()
        .find(|p| p.starts_with("agent 2"))
        .unwrap();
    assert!(
        p2.contains("no result file") && p2.contains("agent-2.json") && p2.contains("exit code 3"),
        "{p2}"
    );
    assert!(!sum.agreed);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_file_of_another_mission_is_refused() {
    let s = scenario();
    let dir = tmp("other");
    let mut r = good(&s).remove(0);
    r.mission_hash = "0123456789abcdef".into();
    std::fs::write(dir.join("agent-0.json"), serde_json::to_vec(&r).unwrap()).unwrap();
    match report::read_agent_file(&s, &dir, 0) {
        AgentFile::Unreadable { message, .. } => {
            assert!(message.contains("another mission"), "{message}")
        }
        other => panic!("{other:?}"),
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn timeout_and_split_fail_the_run() {
    let s = scenario();
    let mut rs = good(&s);
    rs[0].status = AgentStatus::Timeout;
    rs[1].status = AgentStatus::Split;
    rs[1].unreachable = vec![2];
    let sum = summarize(&s, &loaded(rs), &RunInfo::default());
    assert!(!sum.ok);
    assert_eq!(sum.agents[0].status, Outcome::Timeout);
    assert!(sum.problems.iter().any(|p| p.contains("status timeout")));
    assert!(sum
        .problems
        .iter()
        .any(|p| p.contains("split, agents [2] unreachable")));
}

#[test]
fn a_split_with_nobody_unreachable_is_a_problem_that_names_the_agent() {
    // A process suspended past the lease comes back, hears no peer and
    // gives up its tasks: status split, nobody unreachable. The report
    // once took "every unreachable agent was killed" as vacuously true and
    // only noted it, so the run read ok.
    let s = scenario();
    let mut rs = good(&s);
    rs[2].status = AgentStatus::Split;
    rs[2].unreachable = vec![];
    rs[2].released_after_stall = true;
    rs[2].longest_stall_s = 12.3;
    let sum = summarize(&s, &loaded(rs.clone()), &RunInfo::default());
    assert!(!sum.ok);
    assert!(
        sum.problems.iter().any(|p| p.starts_with("agent 2 ")
            && p.contains("suspended for 12.3 s")
            && p.contains("gave up its tasks")),
        "{:?}",
        sum.problems
    );
    assert!(!sum.notes.iter().any(|n| n.contains("which were killed")));
    rs[2].released_after_stall = false;
    let sum = summarize(&s, &loaded(rs), &RunInfo::default());
    assert!(sum
        .problems
        .iter()
        .any(|p| p.starts_with("agent 2 ") && p.contains("finished split")));
}

#[test]
fn split_from_a_killed_agent_only_is_finished() {
    let s = scenario();
    let w = [Some(0), Some(1), Some(0)];
    let mut r0 = result(&s, 0, &["T0", "Mover"], &w);
    let mut r1 = result(&s, 1, &["T1"], &w);
    for r in [&mut r0, &mut r1] {
        r.status = AgentStatus::Split;
        r.unreachable = vec![2];
    }
    let files = vec![
        AgentFile::Loaded(Box::new(r0.clone())),
        AgentFile::Loaded(Box::new(r1)),
        AgentFile::Missing(PathBuf::from("agent-2.json")),
    ];
    let killed = RunInfo {
        killed: [2].into(),
        ..RunInfo::default()
    };
    let sum = summarize(&s, &files, &killed);
    assert!(sum.ok, "{:?}", sum.problems);
    assert!(sum.notes.iter().any(|n| n.contains("which were killed")));
    // Unreachable but not killed: a real split.
    r0.unreachable = vec![1, 2];
    let files = vec![
        AgentFile::Loaded(Box::new(r0)),
        files[1].clone(),
        AgentFile::Missing(PathBuf::from("agent-2.json")),
    ];
    let sum = summarize(&s, &files, &killed);
    assert!(!sum.ok);
    assert!(sum
        .reason()
        .unwrap()
        .contains("finished split, agents [1, 2] unreachable"));
}

#[test]
fn verifier_catches_a_trajectory_through_a_building() {
    let s = scenario();
    // a0 flies straight from (10,10) through the tower to (190,190).
    let text = scenario_toml().replace(
        "position = [40.0, 10.0, 10.0]",
        "position = [190.0, 190.0, 10.0]",
    );
    let s2 = Scenario::from_toml(&text, "fixture.toml").unwrap();
    let rs = vec![
        result(&s2, 0, &["T0"], &WINNERS),
        result(&s2, 1, &["T1"], &WINNERS),
        result(&s2, 2, &["Mover"], &WINNERS),
    ];
    let sum = summarize(&s2, &loaded(rs), &RunInfo::default());
    assert!(!sum.verification.ok && !sum.verification.checks.collision_free && !sum.ok);
    assert!(
        sum.reason()
            .unwrap()
            .contains("verification failed for agent 0"),
        "{:?}",
        sum.reason()
    );
    let _ = s;
}

#[test]
fn verifier_catches_speeding_a_wrong_start_and_a_bid_mismatch() {
    let s = scenario();
    let mut rs = good(&s);
    // Speeding: arrive at T0 in a tenth of the time.
    let leg = &mut rs[0].legs[0];
    leg.arrival /= 10.0;
    leg.bid_arrival = leg.arrival;
    leg.control_points[0][1][3] = leg.arrival;
    rs[0].arrivals[0] = leg.arrival;
    // Wrong start and a bid that differs from the commit.
    rs[1].legs[0].control_points[0][0][0] += 5.0;
    rs[2].legs[0].bid_arrival += 0.5;
    let sum = summarize(&s, &loaded(rs), &RunInfo::default());
    assert!(!sum.verification.checks.speed_ok);
    assert!(!sum.verification.checks.start_ok);
    assert!(!sum.verification.checks.bids_match);
    assert!(!sum.agents[0].verification.as_ref().unwrap().ok);
    assert!(!sum.ok);
}

#[test]
fn separation_finds_the_closest_approach() {
    use report::Trajectory;
    // Two agents crossing head-on, 1 m apart in z: closest at t = 5.
    let a = Trajectory {
        agent: 0,
        start: [0.0, 0.0, 0.0],
        curves: vec![vec![[0.0, 0.0, 0.0, 0.0], [10.0, 0.0, 0.0, 10.0]]],
    };
    let b = Trajectory {
        agent: 1,
        start: [10.0, 0.0, 1.0],
        curves: vec![vec![[10.0, 0.0, 1.0, 0.0], [0.0, 0.0, 1.0, 10.0]]],
    };
    let c = report::check_separation(&[a.clone(), b.clone()], &[0.5, 0.5], 0.0, 20.0);
    let sep = c.closest.clone().unwrap();
    assert!((sep.min_distance_m - 1.0).abs() < 1e-6, "{sep:?}");
    assert!((sep.time_s - 5.0).abs() < 1e-6);
    assert!(sep.ok && c.separated());
    // With the margin the same crossing is too close.
    let c = report::check_separation(&[a.clone(), b], &[0.5, 0.5], 0.5, 20.0);
    assert!(!c.separated() && c.violations.len() == 1, "{c:?}");
    // Hovering after the end, waiting before the start.
    assert_eq!(a.position_at(20.0), [10.0, 0.0, 0.0]);
    assert_eq!(a.position_at(-1.0), [0.0, 0.0, 0.0]);
    let mid = a.position_at(2.5);
    assert!((mid[0] - 2.5).abs() < 1e-9);
    let still = Trajectory {
        agent: 2,
        start: [5.0, 0.2, 0.0],
        curves: vec![],
    };
    let c = report::check_separation(&[a, still], &[0.5, 0.5], 0.0, 20.0);
    let sep = c.closest.unwrap();
    assert!(
        !sep.ok && (sep.min_distance_m - 0.2).abs() < 1e-6,
        "{sep:?}"
    );
}

#[test]
fn table_pictures_and_summary_file() {
    let s = scenario();
    let dir = tmp("pictures");
    // The agreement time, first bids and publication gaps come from the
    // result files (agent logs are not read).
    let mut rs = good(&s);
    rs[1].agreed_after_s = Some(2.5);
    rs[2].first_bundle_s = Some(3.25);
    rs[0].max_publish_gap_ms = 187.0;
    for r in &rs {
        cbba_results::write_result(&dir, r.id, r).unwrap();
    }
    std::fs::write(
        dir.join("agent-1.log"),
        "every agent converged on our digest after_s=9.9\n",
    )
    .unwrap();
    let sum = report::summarize_dir(&s, &dir, &RunInfo::default()).unwrap();
    assert!(sum.ok, "{:?}", sum.problems);
    assert_eq!(sum.agents[1].agreed_after_s, Some(2.5));
    assert_eq!(
        sum.agreement_time_s,
        Some(2.5),
        "the latest agent's, not a log line's"
    );
    assert_eq!(sum.first_bundle_time_s, Some(3.25));
    assert_eq!(sum.max_publish_gap_ms, Some(187.0));
    let table = report::render_table(&sum);
    assert!(table.contains("(agreement known 2.50 s)"), "{table}");
    assert!(table.contains("first bids by 3.25 s"), "{table}");
    assert!(table.contains("publications 187 ms"), "{table}");
    assert!(table.contains("0 a0"), "{table}");
    assert!(table.contains("T0 @ "));
    assert!(table.contains("Mover (moving)"));
    assert!(table.contains("tasks 3/3"));
    assert!(table.contains("RESULT: OK"));
    let path = report::write_summary(&dir, &sum).unwrap();
    let back: Summary = serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap();
    assert_eq!(back, sum);
    let trajs = report::trajectories(&s, &dir, &sum);
    assert_eq!(trajs.len(), 3);
    let files = report::draw_all(&s, &sum, &trajs, &dir).unwrap();
    assert_eq!(files.len(), 5);
    for f in files {
        let text = std::fs::read_to_string(&f).unwrap();
        assert!(
            text.starts_with("<svg") && text.contains("a0") && text.len() > 2000,
            "{}",
            f.display()
        );
    }
    let top = std::fs::read_to_string(dir.join("top-view.svg")).unwrap();
    assert!(top.contains("tower") && top.contains("truck") && top.contains("T1 [a1 @ 3.75 s]"));
    // CBBA_REPORT_KEEP=1 keeps the folder to look at the pictures.
    if std::env::var_os("CBBA_REPORT_KEEP").is_none() {
        let _ = std::fs::remove_dir_all(&dir);
    } else {
        eprintln!("kept {}", dir.display());
    }
}

#[test]
fn geometry_helpers() {
    let hull = report::convex_hull(vec![
        (0.0, 0.0),
        (1.0, 0.0),
        (1.0, 1.0),
        (0.0, 1.0),
        (0.5, 0.5),
        (2.0, 0.5),
    ]);
    assert_eq!(hull.len(), 5);
    assert!(!hull.contains(&(0.5, 0.5)));
    let c = report::clip_rect(
        vec![(-1.0, -1.0), (2.0, -1.0), (2.0, 2.0), (-1.0, 2.0)],
        (0.0, 0.0),
        (1.0, 1.0),
    );
    let area: f64 = (0..c.len())
        .map(|i| {
            let (p, q) = (c[i], c[(i + 1) % c.len()]);
            p.0 * q.1 - q.0 * p.1
        })
        .sum::<f64>()
        / 2.0;
    assert!((area.abs() - 1.0).abs() < 1e-12, "{c:?}");
    assert_eq!(
        report::clip_segment((-1.0, 0.5), (2.0, 0.5), (0.0, 0.0), (1.0, 1.0)),
        Some(((0.0, 0.5), (1.0, 0.5)))
    );
    assert_eq!(
        report::clip_segment((-1.0, 2.0), (2.0, 2.0), (0.0, 0.0), (1.0, 1.0)),
        None
    );
}

#[test]
fn sweep_rows_csv_and_plot() {
    let s = scenario();
    let root = tmp("sweep");
    let ok_dir = root.join("loss0.1_delay50_seed2");
    std::fs::create_dir_all(&ok_dir).unwrap();
    let mut rs = good(&s);
    for (r, t) in rs.iter_mut().zip([1.5, 1.25, 1.0]) {
        r.agreed_after_s = Some(t);
    }
    let sum = summarize(&s, &loaded(rs), &RunInfo::default());
    assert_eq!(sum.agreement_time_s, Some(1.5));
    report::write_summary(&ok_dir, &sum).unwrap();
    let bad_dir = root.join("loss0.5_delay200_seed1");
    std::fs::create_dir_all(&bad_dir).unwrap();
    assert_eq!(
        report::parse_run_name("loss0.3_delay0_seed4"),
        Some((0.3, 0.0, 4))
    );
    assert_eq!(report::parse_run_name("run7"), None);
    let rows = report::read_runs(&[bad_dir.clone(), ok_dir.clone()]).unwrap();
    assert_eq!(rows.len(), 2);
    assert_eq!(
        (rows[0].loss, rows[0].delay_ms, rows[0].seed),
        (0.1, 50.0, 2)
    );
    assert!(rows[0].converged && rows[0].agreed && rows[0].ok);
    assert_eq!(rows[0].convergence_time_s, Some(3.0));
    assert!(!rows[1].converged && rows[1].convergence_time_s.is_none());
    assert!(rows[1].reason.contains("no summary.json"));
    let csv = report::sweep_csv(&rows);
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines[0], report::CSV_HEADER);
    assert!(
        lines[1].starts_with("0.1,50,2,true,true,true,true,3.000,1.500,33,"),
        "{}",
        lines[1]
    );
    assert!(lines[2].starts_with("0.5,200,1,false,"));
    let svg = root.join("sweep.svg");
    report::plot_sweep(&rows, &svg, "test").unwrap();
    assert!(std::fs::read_to_string(&svg)
        .unwrap()
        .contains("did not converge"));
    assert!(report::read_runs(&[root.join("nonsense")]).is_err());
    let _ = std::fs::remove_dir_all(&root);
}

fn cli(args: &[&str]) -> (i32, String, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_cbba-report"))
        .args(args)
        .output()
        .expect("run cbba-report");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn cli_errors_are_one_line_exit_2_and_failures_exit_1() {
    let dir = tmp("cli");
    let cfg = dir.join("fixture.toml");
    std::fs::write(&cfg, scenario_toml()).unwrap();
    let cfg_s = cfg.to_str().unwrap();
    let missing = dir.join("nope");
    let (code, _, err) = cli(&[
        "mission",
        "--config",
        cfg_s,
        "--out",
        missing.to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("no such folder"));
    let (code, _, err) = cli(&[
        "mission",
        "--config",
        "/nonexistent.toml",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("/nonexistent.toml"), "{err}");
    // An empty run folder: the mission fails, with the reason on one line.
    let run = dir.join("run");
    std::fs::create_dir_all(&run).unwrap();
    let (code, out, err) = cli(&[
        "mission",
        "--config",
        cfg_s,
        "--out",
        run.to_str().unwrap(),
        "--no-pictures",
    ]);
    assert_eq!(code, 1, "{out}{err}");
    assert!(
        err.contains("FAILED: agent 0 (a0): no result file"),
        "{err}"
    );
    assert!(run.join("summary.json").is_file());
    // A good run.
    let s = Scenario::load(&cfg).unwrap();
    for r in good(&s) {
        std::fs::write(
            run.join(format!("agent-{}.json", r.id)),
            serde_json::to_vec(&r).unwrap(),
        )
        .unwrap();
    }
    let (code, out, err) = cli(&["mission", "--config", cfg_s, "--out", run.to_str().unwrap()]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains("RESULT: OK") && run.join("space-time-x.svg").is_file());
    let (code, _, err) = cli(&[
        "mission",
        "--config",
        cfg_s,
        "--out",
        run.to_str().unwrap(),
        "--killed",
        "9",
    ]);
    assert_eq!(code, 2, "{err}");
    let (code, out, _) = cli(&["free-ports", "3"]);
    assert_eq!(code, 0);
    let ports: Vec<u16> = out.lines().map(|l| l.parse().unwrap()).collect();
    assert_eq!(ports.len(), 3);
    assert!(ports[0] != ports[1] && ports[1] != ports[2] && ports[0] != ports[2]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_insecure_agent_is_announced_in_the_table() {
    let s = scenario();
    let secure = summarize(&s, &loaded(good(&s)), &RunInfo::default());
    assert!(secure.insecure_agents.is_empty());
    assert!(!report::render_table(&secure).contains("INSECURE"));
    let mut rs = good(&s);
    rs[1].transport = Some(cbba_results::TransportKind::TcpInsecure);
    rs[2].transport = None;
    let sum = summarize(&s, &loaded(rs), &RunInfo::default());
    assert!(
        sum.ok,
        "insecure is announced, not a failure: {:?}",
        sum.problems
    );
    assert_eq!(sum.insecure_agents, vec![1]);
    assert_eq!(sum.transport_unknown, vec![2]);
    let table = report::render_table(&sum);
    assert!(
        table.contains("INSECURE: plain TCP, no authentication (--insecure; agents [1])"),
        "{table}"
    );
}

#[test]
fn bundle_building_counters_per_agent_and_in_total() {
    let s = scenario();
    let mut rs = good(&s);
    for (r, (c, solved)) in rs.iter_mut().zip([(40, 7), (25, 25), (0, 0)]) {
        r.counters.builds = 2;
        r.counters.builds_adopted_stale = 1;
        r.counters.builds_abandoned = 3;
        r.counters.bid_candidates = c;
        r.counters.bid_solved = solved;
        r.counters.bid_pruned = c - solved;
    }
    let sum = summarize(&s, &loaded(rs), &RunInfo::default());
    assert_eq!(
        (
            sum.agents[0].counters.bid_candidates,
            sum.agents[0].counters.bid_solved
        ),
        (40, 7)
    );
    assert_eq!(sum.agents[0].counters.bid_pruned, 33);
    assert_eq!(
        (
            sum.counters.builds,
            sum.counters.bid_candidates,
            sum.counters.bid_solved,
            sum.counters.bid_pruned
        ),
        (6, 65, 32, 33)
    );
    let table = report::render_table(&sum);
    assert!(
        table.contains(
            "bundle building: 6 builds, candidates 65, solved 32, pruned 33 (51 % pruned)"
        ),
        "{table}"
    );
    let row = table
        .lines()
        .find(|l| l.starts_with("0 a0") && l.contains("0.50"))
        .unwrap_or_else(|| panic!("no planning row for a0 in {table}"));
    let cells: Vec<&str> = row.split_whitespace().collect();
    // agent (2 words), first bids, agreed, builds used (stale) / abandoned,
    // candidates, solved, pruned, leg solves, cache hits, sent
    assert_eq!(
        cells[2..],
        ["0.50", "2.00", "2", "(1", "stale)", "/", "3", "40", "7", "33", "3", "4", "10"],
        "{row}"
    );
    // Summaries written before the counters existed still read.
    let mut v = serde_json::to_value(&sum).unwrap();
    v.as_object_mut().unwrap().remove("bid_pruned");
    v["agents"][0].as_object_mut().unwrap().remove("bid_solved");
    let old: Summary = serde_json::from_value(v).unwrap();
    assert_eq!(
        (old.counters.bid_pruned, old.agents[0].counters.bid_solved),
        (0, 0)
    );
}

#[test]
fn scale_runs_medians_tables_and_plot() {
    let s = scenario();
    let root = tmp("scale");
    // Three ok runs of one mission with different walls and first bids,
    // one run whose report never ran.
    let mut dirs = Vec::new();
    for (k, (wall, load)) in [(9.0, "3.50"), (5.0, "1.00"), (7.0, "2.00")]
        .into_iter()
        .enumerate()
    {
        let mut rs = good(&s);
        for r in rs.iter_mut() {
            r.first_bundle_s = Some(r.id as f64 + k as f64);
            r.counters.bid_candidates = 10;
            r.counters.bid_solved = 4;
            r.counters.bid_pruned = 6;
        }
        let info = RunInfo {
            wall_time_s: Some(wall),
            ..RunInfo::default()
        };
        let d = root.join("fixture").join(format!("run-{}", k + 1));
        std::fs::create_dir_all(&d).unwrap();
        report::write_summary(&d, &summarize(&s, &loaded(rs), &info)).unwrap();
        std::fs::write(d.join("loadavg"), format!("{load} 0.5 0.5 1/200 4242\n")).unwrap();
        dirs.push(d);
    }
    let broken = root.join("other").join("run-1");
    std::fs::create_dir_all(&broken).unwrap();
    dirs.push(broken.clone());

    let runs: Vec<report::ScaleRun> = dirs.iter().map(|d| report::read_scale_run(d)).collect();
    assert!(runs[..3].iter().all(|r| r.ok && r.all_done && r.verified));
    assert_eq!(
        (runs[0].agents, runs[0].tasks, runs[0].completed),
        (3, 3, 3)
    );
    assert_eq!(runs[0].load1, Some(3.5));
    // First bids 0, 1, 2 s in run 1: median 1, max 2.
    assert_eq!(
        (runs[0].first_bundle_median_s, runs[0].first_bundle_max_s),
        (Some(1.0), Some(2.0))
    );
    assert_eq!(
        (runs[0].counters.bid_pruned, runs[0].counters.bid_candidates),
        (18, 30)
    );
    assert!(!runs[3].ok && runs[3].reason.contains("no summary.json"));
    assert_eq!(runs[3].mission, "other");

    let groups = report::scale_groups(&runs);
    assert_eq!(groups.len(), 2);
    let g = &groups[0];
    assert_eq!((g.runs, g.ok_runs), (3, 3));
    assert_eq!(g.wall_time_s, Some(7.0), "median of 9, 5, 7");
    assert_eq!(g.wall_range_s, Some((5.0, 9.0)));
    assert_eq!(g.load1, Some(2.0));
    assert_eq!(g.first_bundle_max_s, Some(3.0), "median of 2, 3, 4");
    assert_eq!((groups[1].runs, groups[1].ok_runs), (1, 0));
    assert_eq!(report::median(vec![4.0, 1.0, 3.0, 2.0]), Some(2.5));
    assert_eq!(report::median(vec![]), None);

    let text = report::render_scale(&runs);
    assert!(text.contains("medians per mission:"), "{text}");
    assert!(text.contains("FAILED: no summary.json"), "{text}");
    let md = report::scale_markdown(&runs);
    assert!(
        md.lines()
            .any(|l| l.starts_with("| fixture | 3 × 3 | 7.00 (5.0–9.0) |")
                && l.contains("| 3/3 | 2.0 |")),
        "{md}"
    );
    let csv = report::scale_csv(&runs);
    assert_eq!(csv.lines().next(), Some(report::SCALE_CSV_HEADER));
    assert_eq!(csv.lines().count(), 5);

    // The CLI writes the files and fails because one run failed.
    let out = root.join("bench");
    let mut args = vec!["scale", "--out", out.to_str().unwrap()];
    args.extend(dirs.iter().map(|d| d.to_str().unwrap()));
    let (code, stdout, err) = cli(&args);
    assert_eq!(code, 1, "{stdout}{err}");
    assert!(err.contains("1 of 4 runs failed"), "{err}");
    let svg = std::fs::read_to_string(out.join("scale.svg")).unwrap();
    // (the run without a summary has no size to be drawn at)
    assert!(
        svg.starts_with("<svg") && svg.contains("fixture (3×3)") && svg.contains("leg solves"),
        "{svg}"
    );
    assert_eq!(std::fs::read_to_string(out.join("scale.md")).unwrap(), md);
    // Only the good runs: exit 0.
    let mut args = vec!["scale", "--out", out.to_str().unwrap()];
    args.extend(dirs[..3].iter().map(|d| d.to_str().unwrap()));
    let (code, stdout, err) = cli(&args);
    assert_eq!(code, 0, "{stdout}{err}");
    let _ = std::fs::remove_dir_all(&root);
}

/// Hidden split brain: both sides of a partition that never healed took
/// T0, each with its own view. The report leads with the double
/// assignment, names the task and both agents, shows no winner for it, and
/// the CLI exits 1, from a crafted results folder.
#[test]
fn a_split_brain_plan_with_a_task_in_two_paths_fails_loudly() {
    let s = scenario();
    let mut a = result(&s, 0, &["T0"], &[Some(0), None, None]);
    let mut b = result(&s, 1, &["T1", "T0"], &[Some(1), Some(1), Some(2)]);
    let mut c = result(&s, 2, &["Mover"], &[Some(1), Some(1), Some(2)]);
    a.status = AgentStatus::Split;
    a.unreachable = vec![1, 2];
    b.status = AgentStatus::Split;
    b.unreachable = vec![0];
    c.status = AgentStatus::Split;
    c.unreachable = vec![0];
    let rs = vec![a, b, c];
    let sum = summarize(&s, &loaded(rs.clone()), &RunInfo::default());
    assert!(!sum.ok && !sum.conflict_free);
    assert_eq!(
        sum.double_assigned,
        vec![report::DoubleAssignment {
            task: "T0".into(),
            agents: vec![0, 1]
        }]
    );
    let reason = sum.reason().expect("failed");
    assert!(
        reason.starts_with(
            "conflict: `T0` in the paths of agents 0 and 1 (a0, a1): not a valid plan"
        ),
        "{reason}"
    );
    let table = report::render_table(&sum);
    assert!(
        table.contains("NOT A VALID PLAN: task `T0` is in the paths of 0 a0 and 1 a1"),
        "{table}"
    );
    assert!(table.contains("CONFLICT: 0 a0 + 1 a1"), "{table}");

    // The same through the CLI, from files on disk.
    let dir = tmp("split-brain");
    let cfg = dir.join("fixture.toml");
    std::fs::write(&cfg, scenario_toml()).unwrap();
    let run = dir.join("run");
    std::fs::create_dir_all(&run).unwrap();
    for r in &rs {
        std::fs::write(
            run.join(format!("agent-{}.json", r.id)),
            serde_json::to_vec(r).unwrap(),
        )
        .unwrap();
    }
    let (code, out, err) = cli(&[
        "mission",
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        run.to_str().unwrap(),
        "--no-pictures",
    ]);
    assert_eq!(code, 1, "{out}{err}");
    assert!(
        err.contains("FAILED: conflict: `T0` in the paths of agents 0 and 1 (a0, a1)"),
        "{err}"
    );
    assert!(out.contains("NOT A VALID PLAN"), "{out}");
    assert!(!out.contains("RESULT: OK"), "{out}");
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(run.join("summary.json")).unwrap()).unwrap();
    assert_eq!(json["double_assigned"][0]["task"], "T0");
    assert_eq!(json["ok"], false);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_task_in_three_paths_names_all_three() {
    let s = scenario();
    let w = [Some(0), Some(1), Some(2)];
    let rs = vec![
        result(&s, 0, &["T0"], &w),
        result(&s, 1, &["T1", "T0"], &w),
        result(&s, 2, &["T0"], &w),
    ];
    let sum = summarize(&s, &loaded(rs), &RunInfo::default());
    assert_eq!(sum.double_assigned[0].agents, vec![0, 1, 2]);
    assert!(
        sum.problems[0].contains("agents 0, 1 and 2 (a0, a1, a2)"),
        "{:?}",
        sum.problems
    );
}

#[test]
fn a_second_process_with_an_agents_id_is_flagged() {
    let s = scenario();
    let mut rs = good(&s);
    rs[1].duplicate_id = Some(
        "a second process ran as agent 1 (incarnation 5-00ff, started later): it yields".into(),
    );
    let sum = summarize(&s, &loaded(rs.clone()), &RunInfo::default());
    assert!(!sum.ok);
    assert!(
        sum.problems
            .iter()
            .any(|p| p.contains("agent 1 (a1): a second process ran as agent 1")),
        "{:?}",
        sum.problems
    );
    // The younger process's file beside the older's: flagged from the folder.
    let dir = tmp("duplicate");
    for r in good(&s) {
        std::fs::write(
            dir.join(format!("agent-{}.json", r.id)),
            serde_json::to_vec(&r).unwrap(),
        )
        .unwrap();
    }
    let ok = report::summarize_dir(&s, &dir, &RunInfo::default()).unwrap();
    assert!(ok.ok, "{:?}", ok.problems);
    let mut d = good(&s)[2].clone();
    d.status = AgentStatus::DuplicateId;
    std::fs::write(
        dir.join("agent-2.duplicate-00000000000000ff.json"),
        serde_json::to_vec(&d).unwrap(),
    )
    .unwrap();
    let sum = report::summarize_dir(&s, &dir, &RunInfo::default()).unwrap();
    assert!(!sum.ok);
    assert!(
        sum.problems.iter().any(|p| p
            == "agent 2 (a2): a second process with its id ran and yielded (agent-2.duplicate-00000000000000ff.json)"),
        "{:?}",
        sum.problems
    );
    let _ = std::fs::remove_dir_all(&dir);
    // The yielding process's own status, had its file been read.
    rs[1].status = AgentStatus::DuplicateId;
    let sum = summarize(&s, &loaded(rs), &RunInfo::default());
    assert_eq!(sum.agents[1].status, Outcome::DuplicateId);
    assert!(sum
        .problems
        .iter()
        .any(|p| p.contains("status duplicate_id")));
}

/// Two agents flying head-on along y = 150, 1 m apart in z: their straight
/// legs cross at x = 100 at the same instant (1 m apart, 1.5 m needed with
/// radii 0.5 and the default 0.5 m margin). `planner` is appended as is.
fn crossing(planner: &str) -> (Scenario, Vec<AgentResult>) {
    let toml = testkit::ScenarioToml::new("crossing", 60.0)
        .world([0.0; 3], [200.0, 200.0, 50.0])
        .agent_defaults(10.0, 3, 0.5)
        .agent("west", [10.0, 150.0, 10.0])
        .agent("east", [190.0, 150.0, 11.0])
        .task("TE", [180.0, 150.0, 10.0], 100.0)
        .task("TW", [20.0, 150.0, 11.0], 100.0)
        .section(planner)
        .to_string();
    let s = Scenario::from_toml(&toml, "crossing.toml").expect("crossing scenario");
    let w = [Some(0), Some(1)];
    let rs = vec![result(&s, 0, &["TE"], &w), result(&s, 1, &["TW"], &w)];
    (s, rs)
}

#[test]
fn agents_too_close_fail_the_mission_naming_pair_time_and_distance() {
    let (s, rs) = crossing("");
    let sum = summarize(&s, &loaded(rs), &RunInfo::default());
    assert!(!sum.ok && !sum.verification.ok && !sum.verification.separated);
    // Verified otherwise: only separation fails.
    assert!(sum
        .agents
        .iter()
        .all(|a| a.verification.as_ref().unwrap().ok));
    let reason = sum.reason().unwrap();
    assert!(
        reason.starts_with(
            "separation: agents 0 (west) and 1 (east) 1.00 m apart at t = 11.25 s, need 1.50 m"
        ),
        "{reason}"
    );
    let m = sum.verification.min_separation_m.unwrap();
    assert!((m + 0.5).abs() < 1e-4, "{m}");
    assert_eq!(sum.separation_violations.len(), 1);
    let table = report::render_table(&sum);
    assert!(table.contains("separated NO"), "{table}");
    assert!(table.contains("RESULT: FAILED: separation: agents 0 (west) and 1 (east)"));
    let v = serde_json::to_value(&sum).unwrap();
    assert_eq!(v["verification"]["separated"], false);
    assert!(v["verification"]["min_separation_m"].is_f64());
    // Raised 1.1 m apart in z and with no margin, the same crossing is fine.
    let (s, mut rs) = crossing("[planner]\nseparation_margin = 0.0\n");
    for p in rs[1].legs[0].control_points[0].iter_mut() {
        p[2] += 0.1;
    }
    let ok = report::check(&s, &rs.iter().collect::<Vec<_>>(), &Default::default());
    let sep = ok.separation.as_ref().unwrap();
    assert!(
        ok.verification.separated && (sep.clearance_m - 0.1).abs() < 1e-6,
        "{sep:?}"
    );
}

#[test]
fn without_deconfliction_separation_is_measured_not_required() {
    let (s, rs) = crossing("[planner]\ndeconflict = false\n");
    let sum = summarize(&s, &loaded(rs), &RunInfo::default());
    assert!(sum.ok, "{:?}", sum.problems);
    assert!(sum.verification.ok && !sum.verification.separated);
    let note = sum
        .notes
        .iter()
        .find(|n| n.starts_with("not deconflicted"))
        .unwrap();
    assert!(
        note.contains(
            "(planner.deconflict = false): closest pair agents 0 (west) and 1 (east) 1.00 m apart"
        ),
        "{note}"
    );
}

#[test]
fn straight_line_bids_need_not_equal_commits() {
    // The flown arrival differs from the bid's: a failure with ST-GCS bids,
    // a note with straight-line bids.
    let (s, mut rs) = crossing("[planner]\ndeconflict = false\n");
    rs[0].legs[0].bid_arrival -= 0.75;
    let sum = summarize(&s, &loaded(rs.clone()), &RunInfo::default());
    assert!(!sum.ok && !sum.verification.checks.bids_match);
    let (s, _) = crossing("[planner]\ndeconflict = false\nbids = \"straight-line\"\n");
    for r in &mut rs {
        r.mission_hash = format!("{:016x}", s.mission_hash());
    }
    let sum = summarize(&s, &loaded(rs), &RunInfo::default());
    assert!(sum.ok, "{:?}", sum.problems);
    assert!(sum.verification.checks.bids_match);
    assert!((sum.verification.checks.max_bid_gap_s - 0.75).abs() < 1e-9);
    assert!(sum
        .notes
        .iter()
        .any(|n| n.starts_with("straight-line bids: flown arrivals differ")));
    assert_eq!(sum.bids, Some(scenario::Bids::StraightLine));
    assert!(sum.total_cost > 0.0);
}
