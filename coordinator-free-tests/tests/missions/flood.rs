//! Issue 13, hostile load and a suspended agent, with real processes:
//! a rogue zenoh session floods the agents' keys for 5 s at 1000
//! valid-shaped messages per second plus payloads above 1 MiB, and an
//! agent is SIGSTOPped past the zenoh lease (10 s) and then SIGCONTed.

use super::common::*;
use agent::{InputLimits, Keys, StateMessage, DEFAULT_CLOCK_SLACK_MS, MAX_MESSAGE_BYTES};
use std::time::{Duration, Instant};

/// Largest VmRSS and VmHWM seen per agent (KiB).
#[derive(Debug, Clone, Default)]
struct Peaks {
    rss: Vec<u64>,
    hwm: Vec<u64>,
    samples: usize,
}

impl Peaks {
    fn new(n: usize) -> Peaks {
        Peaks {
            rss: vec![0; n],
            hwm: vec![0; n],
            samples: 0,
        }
    }
    fn sample(&mut self, m: &Mission) {
        for i in 0..self.rss.len() {
            if let Some(mem) = m.pid(i).and_then(memory) {
                self.rss[i] = self.rss[i].max(mem.rss_kib);
                self.hwm[i] = self.hwm[i].max(mem.hwm_kib);
                self.samples += 1;
            }
        }
    }
    fn max_rss_mib(&self) -> f64 {
        self.rss.iter().copied().max().unwrap_or(0) as f64 / 1024.0
    }
}

/// Samples every 50 ms until every agent has exited (bounded by `limit`).
fn sample_until_exit(m: &mut Mission, peaks: &mut Peaks, limit: Duration) {
    let end = Instant::now() + limit;
    while Instant::now() < end && (0..m.n()).any(|i| m.running(i)) {
        peaks.sample(m);
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Valid-shaped forgeries of agent k's real message: a counter beyond the
/// clock slack, bids above the scenario's bound, another scenario's
/// digest, and the real message replayed unchanged.
fn flood_variants(real: &StateMessage, max_bid: f64) -> Vec<Vec<u8>> {
    let mut ahead = real.clone();
    ahead.cbba.counter = unix_ms() + 10 * DEFAULT_CLOCK_SLACK_MS;
    let mut bids = real.clone();
    bids.cbba.y = vec![max_bid * 1e3; bids.cbba.y.len()];
    bids.cbba.z = vec![Some(real.cbba.sender); bids.cbba.z.len()];
    bids.cbba.counter += 1;
    let mut foreign = real.clone();
    foreign.mission_hash ^= 1;
    [ahead, bids, foreign, real.clone()]
        .into_iter()
        .map(|m| m.sealed().encode())
        .collect()
}

#[test]
fn a_flood_and_oversized_payloads_leave_memory_bounded_and_the_team_done() -> anyhow::Result<()> {
    // Undisturbed baseline, sampled the same way.
    // Plain TCP (`--insecure`) for both runs: the flood must reach the
    // agents (over mTLS a client without a mission key gets no link at all,
    // tests/missions/tls.rs), so their own input limits are what is tested.
    let mut b = Mission::start("flood-baseline", &fixture("flood.toml"))?;
    b.insecure = true;
    b.spawn_all()?;
    let mut base = Peaks::new(b.n());
    sample_until_exit(&mut b, &mut base, LIMIT);
    for e in b.wait_all(Duration::from_secs(5))? {
        assert_eq!(e.code, Some(0), "baseline agent {}: {}", e.id, e.stderr);
    }
    let base_r = b.results(&(0..b.n()).collect::<Vec<_>>())?;
    assert_team(&b.scenario, &base_r, true);
    drop(b);

    let mut m = Mission::start("flood", &fixture("flood.toml"))?;
    m.insecure = true;
    let n = m.n();
    let max_bid = InputLimits::from_scenario(&m.scenario).max_bid;
    let obs = spawn_all_heard(&mut m)?;
    let real: Vec<StateMessage> = (0..n).map(|k| obs.latest(k).expect("heard")).collect();
    drop(obs);
    let keys = Keys::new(&m.scenario.mission.name);
    let msgs: Vec<(String, Vec<u8>)> = (0..n)
        .flat_map(|k| {
            let key = keys.state(k);
            flood_variants(&real[k], max_bid)
                .into_iter()
                .map(move |b| (key.clone(), b))
        })
        .collect();
    let endpoints: Vec<String> = (0..n).map(|i| m.endpoint(i)).collect();
    let rogue = RoguePublisher::connect(&endpoints)?;
    let oversized = [vec![0u8; MAX_MESSAGE_BYTES + 1], vec![0u8; 2 << 20]];
    let mut during = Peaks::new(n);
    let (mut sent, mut sent_big) = (0u64, 0u64);
    let t0 = Instant::now();
    let flood = Duration::from_secs(5);
    let mut next_big = t0;
    let mut next_sample = t0;
    while t0.elapsed() < flood {
        // 1000 per second on schedule.
        let due = (t0.elapsed().as_micros() / 1000) as u64 + 1;
        while sent < due {
            let (key, bytes) = &msgs[sent as usize % msgs.len()];
            rogue.put(key, bytes.clone())?;
            sent += 1;
        }
        let now = Instant::now();
        if now >= next_big {
            for big in &oversized {
                rogue.put(&keys.state(sent_big as usize % n), big.clone())?;
                sent_big += 1;
            }
            next_big += Duration::from_millis(250);
        }
        if now >= next_sample {
            during.sample(&m);
            next_sample += Duration::from_millis(100);
        }
        std::thread::sleep(Duration::from_micros(500));
    }
    let flood_s = t0.elapsed().as_secs_f64();
    drop(rogue);
    let mut after = Peaks::new(n);
    sample_until_exit(&mut m, &mut after, LIMIT);
    let exits = m.wait_all(Duration::from_secs(5))?;
    for e in &exits {
        assert_eq!(e.code, Some(0), "agent {}: {}", e.id, e.stderr);
    }
    // Heartbeat gaps <= 2 x heartbeat_ms are asserted by `results`.
    let r = m.results(&(0..n).collect::<Vec<_>>())?;
    describe(&m, &r);
    eprintln!(
        "cfst: flood: {sent} valid-shaped + {sent_big} oversized messages in {flood_s:.2} s; \
         peak VmRSS undisturbed {:.1} MiB, during the flood {:.1} MiB, after {:.1} MiB; \
         VmHWM {:?} KiB vs undisturbed {:?} KiB; largest publication gap {:.0} ms",
        base.max_rss_mib(),
        during.max_rss_mib(),
        after.max_rss_mib(),
        after.hwm,
        base.hwm,
        r.iter().map(|a| a.max_publish_gap_ms).fold(0.0, f64::max)
    );
    assert!(
        sent as f64 >= 900.0 * flood_s,
        "the flood was {sent} messages in {flood_s:.2} s, not 1000/s"
    );
    assert!(
        during.samples > 0 && after.samples > 0,
        "memory never sampled"
    );
    assert_team(&m.scenario, &r, true);
    // Bounded: the flood pushed ~5000 small and ~60 MiB of oversized
    // payloads at every agent; buffering them would show here (figures in
    // docs/benchmarks.md, Security).
    let bound_kib = base.rss.iter().copied().max().unwrap_or(0) + 16 * 1024;
    for i in 0..n {
        let peak = during.rss[i].max(after.rss[i]).max(after.hwm[i]);
        assert!(
            peak <= bound_kib,
            "agent {i}: {peak} KiB resident under the flood, bound {bound_kib} KiB (undisturbed peak + 16 MiB)"
        );
    }
    for a in &r {
        let c = &a.counters;
        assert!(
            c.rejected_ahead > 0 && c.rejected_bid > 0 && c.rejected_foreign > 0,
            "agent {}: not every forgery was rejected and counted: {c:?}",
            a.id
        );
        // What it could not even look at was superseded in its inbox.
        let accounted = c.messages_rejected + c.inbox_superseded;
        assert!(
            accounted as f64 >= 0.5 * sent as f64,
            "agent {}: only {accounted} of {sent} flood messages rejected or superseded",
            a.id
        );
    }
    assert_eq!(assignment(&r[0]), assignment(&base_r[0]), "outcome changed");
    Ok(())
}

#[test]
fn an_agent_stopped_past_the_lease_then_continued_leaves_no_task_in_two_paths() -> anyhow::Result<()>
{
    let mut m = Mission::start("sigstop", &fixture("rogue.toml"))?;
    m.spawn_all()?;
    let obs = m.observer()?;
    let held = wait_first_bundle(&m, &obs, 3);
    drop(obs);
    assert!(!held.is_empty(), "agent 3 bid on nothing");
    assert!(!m.out.join("agent-3.json").exists(), "agent 3 already done");
    m.signal(3, "STOP")?;
    // Past the zenoh lease (10 s): its links and token expire.
    std::thread::sleep(Duration::from_secs(12));
    assert!(m.running(3), "a stopped process exited");
    m.signal(3, "CONT")?;
    let exits = m.wait_all(LIMIT)?;
    for e in &exits {
        assert_eq!(e.code, Some(0), "agent {}: {}", e.id, e.stderr);
    }
    // Agents 0..2 kept their heartbeat; agent 3's loop was frozen.
    let mut r = m.results(&[0, 1, 2])?;
    r.push(m.result(3)?);
    describe(&m, &r);
    eprintln!(
        "cfst: sigstop: agent 3 held {held:?}; statuses {:?}; agent 3 stalled {:.1} s, released {}",
        r.iter().map(|a| a.status).collect::<Vec<_>>(),
        r[3].longest_stall_s,
        r[3].released_after_stall
    );
    assert!(r[3].longest_stall_s >= 10.0, "agent 3 was not seen stalled");
    let inv = invariants(&m.scenario, &r);
    assert!(
        inv.double_assigned.is_empty(),
        "a task in two paths: {:?}\n{:?}",
        inv.double_assigned,
        inv.problems
    );
    // The report says the same, and names whatever did not end done.
    let sum = report::summarize_dir(&m.scenario, &m.out, &report::RunInfo::default())?;
    assert!(sum.double_assigned.is_empty(), "{:?}", sum.problems);
    for a in &r {
        if a.status != agent::AgentStatus::Done {
            let label = format!("agent {} ", a.id);
            assert!(
                sum.problems.iter().any(|p| p.starts_with(&label)),
                "agent {} ended {:?} and the report does not say so: {:?}",
                a.id,
                a.status,
                sum.problems
            );
        }
    }
    if sum.ok {
        assert_team(&m.scenario, &r[..3], false);
    }
    Ok(())
}
