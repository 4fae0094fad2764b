//! The bundle worker: one OS thread that owns the scorer (the ST-GCS leg
//! cache) and runs bundle builds, so the agent's event loop never plans.
//!
//! The thread first builds the scorer (for ST-GCS bids that builds the
//! world graph, seconds on a city), then serves jobs in order. A build can
//! be abandoned: the scorer is wrapped so that, once the build's cancel
//! flag is set, every further leg is refused without a solve (the build
//! then ends at once and its result is dropped). A leg solve already
//! running finishes first: that is the "next leg boundary". Refused legs
//! never reach the scorer's cache.
//!
//! After each build the worker also records the committed trajectory of
//! the built path ([`Commit`], legs answered from the cache), so the
//! driver always has the trajectory of the last finished build at hand,
//! even when it must stop while a solve is running.

use cbba::{AnyScorer, CbbaAgent, Leg, PathEval, Scorer, ScorerStats};
use cbba_results::LegResult;
use scenario::Scenario;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc as std_mpsc, Arc};
use std::time::Instant;
use stgcs::{Departure, Plan};
use tokio::sync::mpsc;
use tracing::{debug, info};

/// The committed trajectory of one CBBA state.
#[derive(Debug, Clone, PartialEq)]
pub struct Commit {
    /// Bundle (selection order) of the state it was made for.
    pub bundle: Vec<usize>,
    /// Path (execution order) it plans.
    pub path: Vec<usize>,
    /// Arrival at each task of `path` (s).
    pub arrivals: Vec<f64>,
    /// Arrival at the last task plus its service time; 0 with no tasks.
    pub finish_time: f64,
    /// One leg per task of `path`.
    pub legs: Vec<LegResult>,
    /// The scorer's counters when it was made.
    pub stats: ScorerStats,
    /// Bundle-building counters (candidates, solved, pruned) then.
    pub bundle_stats: cbba::BundleStats,
    /// Unassigned tasks it left alone though its bundle had room, and why
    /// ([`cbba::CbbaAgent::declined`]).
    pub declined: Vec<(usize, cbba::Declined)>,
}

/// What the worker sends back.
#[derive(Debug)]
pub enum Report {
    /// The scorer is built (`secs` it took).
    Ready { secs: f64 },
    /// The scorer could not be built: the agent cannot bid.
    Failed(cbba::CbbaError),
    /// Build `gen` ended: the built state and its commit, or `None`s if it
    /// was abandoned.
    Built {
        gen: u64,
        agent: Option<Box<CbbaAgent>>,
        commit: Option<Commit>,
        secs: f64,
    },
    /// The answer to [`BundleWorker::commit`].
    Committed(Commit),
}

enum Job {
    Build {
        gen: u64,
        agent: Box<CbbaAgent>,
        cancel: Arc<AtomicBool>,
    },
    Commit(Box<CbbaAgent>),
}

/// Handle of the worker thread. Dropping it ends the thread after its
/// current job.
pub struct BundleWorker {
    jobs: std_mpsc::Sender<Job>,
    /// Cancel flags of builds sent and not yet reported, by generation.
    pending: Vec<(u64, Arc<AtomicBool>)>,
}

impl BundleWorker {
    /// Starts the worker for agent `me`; reports arrive on the receiver
    /// (which closes if the thread dies).
    pub fn spawn(
        scenario: Scenario,
        me: usize,
    ) -> std::io::Result<(BundleWorker, mpsc::UnboundedReceiver<Report>)> {
        let (jobs, rx) = std_mpsc::channel::<Job>();
        let (tx, reports) = mpsc::unbounded_channel();
        std::thread::Builder::new()
            .name(format!("worker-{me}"))
            .spawn(move || serve(scenario, me, rx, tx))?;
        Ok((
            BundleWorker {
                jobs,
                pending: Vec::new(),
            },
            reports,
        ))
    }

    /// Starts building `agent`'s bundle as generation `gen`.
    pub fn build(&mut self, gen: u64, agent: Box<CbbaAgent>) {
        let cancel = Arc::new(AtomicBool::new(false));
        self.pending.push((gen, cancel.clone()));
        let _ = self.jobs.send(Job::Build { gen, agent, cancel });
    }

    /// Abandons build `gen` at its next leg.
    pub fn abandon(&mut self, gen: u64) {
        for (g, c) in &self.pending {
            if *g == gen {
                c.store(true, Ordering::Relaxed);
            }
        }
    }

    /// Abandons every build not yet reported.
    pub fn abandon_all(&mut self) {
        for (_, c) in &self.pending {
            c.store(true, Ordering::Relaxed);
        }
    }

    /// Notes that build `gen` was reported.
    pub fn reported(&mut self, gen: u64) {
        self.pending.retain(|(g, _)| *g != gen);
    }

    /// Whether a build is queued or running.
    pub fn busy(&self) -> bool {
        !self.pending.is_empty()
    }

    /// Asks for the commit of `agent`'s path ([`Report::Committed`]).
    pub fn commit(&mut self, agent: Box<CbbaAgent>) {
        let _ = self.jobs.send(Job::Commit(agent));
    }
}

/// The scorer as a build sees it: refuses every leg once cancelled.
struct Cancellable<'a> {
    inner: &'a mut AnyScorer,
    cancel: &'a AtomicBool,
}

impl Scorer for Cancellable<'_> {
    fn start(&self) -> Departure {
        self.inner.start()
    }
    fn n_tasks(&self) -> usize {
        self.inner.n_tasks()
    }
    fn leg(&mut self, from: &Departure, task: usize) -> Option<Leg> {
        if self.cancel.load(Ordering::Relaxed) {
            return None;
        }
        self.inner.leg(from, task)
    }
    fn stats(&self) -> ScorerStats {
        self.inner.stats()
    }
    fn leg_plans(&mut self, path: &[usize]) -> Option<Vec<Arc<Plan>>> {
        self.inner.leg_plans(path)
    }
    fn cost_lower_bound(&self, from: &Departure, path: &[usize]) -> Option<f64> {
        self.inner.cost_lower_bound(from, path)
    }
    /// Solving ahead stops too once cancelled.
    fn prefetch(&mut self, paths: &[(Departure, Vec<usize>)], threads: usize) {
        if !self.cancel.load(Ordering::Relaxed) {
            self.inner.prefetch(paths, threads)
        }
    }
    /// A batch (the unit of parallel leg solves) is refused as a whole
    /// once cancelled: the leg boundary of a parallel search.
    fn evaluate_many(
        &mut self,
        paths: &[(Departure, Vec<usize>)],
        threads: usize,
    ) -> Vec<PathEval> {
        if self.cancel.load(Ordering::Relaxed) {
            return paths
                .iter()
                .map(|_| PathEval {
                    legs: Vec::new(),
                    feasible: false,
                })
                .collect();
        }
        self.inner.evaluate_many(paths, threads)
    }
}

/// Niceness of the worker thread (and the solver threads it starts): on a
/// loaded host the event loops of every agent get the CPU first, so
/// heartbeats and messages stay on time while the workers share the rest.
/// Mild on purpose: at 10 the workers starved next to a parallel compile.
pub const WORKER_NICE: i32 = 5;

/// Lowers this thread's scheduling priority (Linux: niceness is per thread
/// and inherited by the threads it starts). Best effort: a failure only
/// costs heartbeat punctuality under load.
fn lower_priority() {
    #[cfg(target_os = "linux")]
    {
        // SAFETY: plain system calls on the calling thread's own id.
        let rc = unsafe {
            let tid = libc::syscall(libc::SYS_gettid) as libc::id_t;
            libc::setpriority(libc::PRIO_PROCESS, tid, WORKER_NICE)
        };
        if rc != 0 {
            debug!("could not lower the worker thread's priority");
        }
    }
}

fn serve(
    scenario: Scenario,
    me: usize,
    jobs: std_mpsc::Receiver<Job>,
    reports: mpsc::UnboundedSender<Report>,
) {
    lower_priority();
    let t0 = Instant::now();
    let mut scorer = match AnyScorer::from_scenario(&scenario, me, None) {
        Ok(s) => s,
        Err(e) => {
            let _ = reports.send(Report::Failed(e));
            return;
        }
    };
    let secs = t0.elapsed().as_secs_f64();
    info!(after_s = secs, "scorer ready");
    let _ = reports.send(Report::Ready { secs });
    while let Ok(job) = jobs.recv() {
        let report = match job {
            Job::Build {
                gen,
                mut agent,
                cancel,
            } => {
                let t = Instant::now();
                agent.build_bundle(&mut Cancellable {
                    inner: &mut scorer,
                    cancel: &cancel,
                });
                let secs = t.elapsed().as_secs_f64();
                if cancel.load(Ordering::Relaxed) {
                    debug!(gen, secs, "build abandoned");
                    Report::Built {
                        gen,
                        agent: None,
                        commit: None,
                        secs,
                    }
                } else {
                    debug!(gen, secs, bundle = ?agent.bundle(), "build finished");
                    let commit = commit(&scenario, &agent, &mut scorer);
                    Report::Built {
                        gen,
                        agent: Some(agent),
                        commit: Some(commit),
                        secs,
                    }
                }
            }
            Job::Commit(agent) => Report::Committed(commit(&scenario, &agent, &mut scorer)),
        };
        if reports.send(report).is_err() {
            return;
        }
    }
}

/// The curves of a leg followed by the hover at the meeting point during
/// the task's service time (until the next leg departs), so the committed
/// trajectory is continuous in time and the verifier checks the hover too.
fn with_service(mut curves: Vec<Vec<[f64; 4]>>, until: f64) -> Vec<Vec<[f64; 4]>> {
    if let Some(&last) = curves.last().and_then(|c| c.last()) {
        if until > last[3] {
            curves.push(vec![last, [last[0], last[1], last[2], until]]);
        }
    }
    curves
}

/// The committed trajectory of `agent`'s path: its legs from the scorer
/// (the bid cache, so the arrivals bid are the arrivals flown).
fn commit(scenario: &Scenario, agent: &CbbaAgent, scorer: &mut AnyScorer) -> Commit {
    let committed = agent.committed(scorer);
    let plans = scorer.leg_plans(&committed.path);
    let declined = (0..scenario.tasks.len())
        .filter_map(|j| agent.declined(scorer, j).map(|d| (j, d)))
        .collect();
    let legs: Vec<LegResult> = committed
        .legs
        .iter()
        .enumerate()
        .map(|(i, leg)| {
            let plan = plans.as_ref().and_then(|p| p.get(i));
            LegResult {
                task: scenario.tasks[leg.task].name.clone(),
                depart: leg.departure.time,
                arrival: plan.map_or(leg.arrival_time, |p| p.arrival_time),
                bid_arrival: leg.arrival_time,
                cost: leg.cost,
                lower_bound: plan.map_or(Some(leg.cost), |p| p.lower_bound),
                control_points: with_service(
                    plan.map_or_else(
                        || {
                            // Straight line: one segment, depart → meet.
                            let d = leg.departure;
                            let p = scenario.tasks[leg.task].position_at(leg.arrival_time);
                            vec![vec![
                                [d.position[0], d.position[1], d.position[2], d.time],
                                [p[0], p[1], p[2], leg.arrival_time],
                            ]]
                        },
                        |p| p.control_points.clone(),
                    ),
                    leg.next.time,
                ),
            }
        })
        .collect();
    let finish_time = committed.path.last().map_or(0.0, |&j| {
        committed.finish_time() + scenario.tasks[j].duration
    });
    Commit {
        bundle: agent.bundle().to_vec(),
        path: committed.path.clone(),
        arrivals: committed.arrivals.clone(),
        finish_time,
        legs,
        stats: scorer.stats(),
        bundle_stats: agent.bundle_stats(),
        declined,
    }
}
