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

use crate::node::ReserveJob;
use cbba::{AnyScorer, CbbaAgent, Leg, PathEval, Reservation, Scorer, ScorerStats, StgcsScorer};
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
    /// The whole trajectory as a space-time polyline ([`plan_points`]):
    /// the agent's entry in the plan book.
    pub points: Vec<[f64; 4]>,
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
        reserve: Option<Box<ReserveJob>>,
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

    /// Starts building `agent`'s bundle as generation `gen`, planning
    /// around `reserve` (deconfliction).
    pub fn build(&mut self, gen: u64, agent: Box<CbbaAgent>, reserve: Option<Box<ReserveJob>>) {
        let cancel = Arc::new(AtomicBool::new(false));
        self.pending.push((gen, cancel.clone()));
        let _ = self.jobs.send(Job::Build {
            gen,
            agent,
            cancel,
            reserve,
        });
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
    /// The inner scorer's own path evaluation (with deconfliction it
    /// checks the final hover there); refused once cancelled.
    fn evaluate_from(&mut self, from: &Departure, path: &[usize]) -> PathEval {
        if self.cancel.load(Ordering::Relaxed) {
            return PathEval {
                legs: Vec::new(),
                feasible: false,
            };
        }
        self.inner.evaluate_from(from, path)
    }
    fn feasible_alone(&mut self, from: &Departure, path: &[usize]) -> Option<bool> {
        self.inner.feasible_alone(from, path)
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
    // Straight-line bids are flown with ST-GCS trajectories (the baseline
    // of the paper's comparison, docs/deconfliction.md).
    let mut flyer = match scenario.planner.bids {
        scenario::Bids::Stgcs => None,
        scenario::Bids::StraightLine => match stgcs_flyer(&scenario, me) {
            Ok(f) => Some(f),
            Err(e) => {
                let _ = reports.send(Report::Failed(e));
                return;
            }
        },
    };
    // The reservation version the scorers plan around.
    let mut reserved: Option<u64> = None;
    let secs = t0.elapsed().as_secs_f64();
    info!(after_s = secs, "scorer ready");
    let _ = reports.send(Report::Ready { secs });
    while let Ok(job) = jobs.recv() {
        let report = match job {
            Job::Build {
                gen,
                mut agent,
                cancel,
                reserve,
            } => {
                let t = Instant::now();
                if let Some(r) = reserve {
                    if reserved != Some(r.version) {
                        let res = reservations(&scenario, &r.plans);
                        let margin = scenario.planner.separation_margin;
                        scorer.set_reservations(res.clone(), margin);
                        if let Some(f) = &mut flyer {
                            f.set_reservations(res, margin);
                        }
                        reserved = Some(r.version);
                    }
                    // Bids = what is flown: when the current path no longer
                    // flies the trajectory its bids were made with, bid again.
                    if r.honest_under != r.version && flyer.is_none() && !agent.path().is_empty() {
                        let (_, _, legs) = flown(&scenario, &agent, &mut scorer, None);
                        let points =
                            plan_points(scenario.agents[me].start, &legs, scenario.mission.horizon);
                        if r.own_plan.as_ref() != Some(&points) {
                            info!(gen, bundle = ?agent.bundle(), "a higher-priority plan changed this path: bidding again");
                            agent.release_all();
                        }
                    }
                }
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
                    let commit = commit(&scenario, &agent, &mut scorer, flyer.as_mut());
                    Report::Built {
                        gen,
                        agent: Some(agent),
                        commit: Some(commit),
                        secs,
                    }
                }
            }
            Job::Commit(agent) => {
                Report::Committed(commit(&scenario, &agent, &mut scorer, flyer.as_mut()))
            }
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

/// The ST-GCS scorer that flies straight-line bids.
fn stgcs_flyer(scenario: &Scenario, me: usize) -> Result<StgcsScorer, cbba::CbbaError> {
    let radius = scenario.agents[me].radius;
    let graph = Arc::new(stgcs::WorldGraph::build(scenario, radius)?);
    StgcsScorer::from_scenario(scenario, me, graph)
}

/// The higher-priority agents' plans as reservations.
fn reservations(scenario: &Scenario, plans: &[(usize, Vec<[f64; 4]>)]) -> Vec<Reservation> {
    plans
        .iter()
        .filter(|(k, _)| *k < scenario.agents.len())
        .map(|(k, points)| Reservation {
            agent: *k,
            radius: scenario.agents[*k].radius,
            points: points.clone(),
        })
        .collect()
}

/// The legs `agent`'s path is flown with: the bid legs (ST-GCS bids), or
/// with `flyer` the ST-GCS legs of the path that straight-line bids won
/// (up to the first it cannot fly). Also returns the bid legs' path and
/// the flown path (task ids; a prefix of the bid path).
fn flown(
    scenario: &Scenario,
    agent: &CbbaAgent,
    scorer: &mut AnyScorer,
    flyer: Option<&mut StgcsScorer>,
) -> (cbba::CommittedPath, Vec<usize>, Vec<LegResult>) {
    let bid = agent.committed(scorer);
    // The trajectories of the legs that can be flown: an infeasible path
    // has none of its own, its feasible prefix does.
    let (legs, path, plans) = match flyer {
        None => {
            let path: Vec<usize> = bid.legs.iter().map(|l| l.task).collect();
            let plans = scorer.leg_plans(&path);
            (bid.legs.clone(), path, plans)
        }
        Some(f) => {
            let eval = f.evaluate(&bid.path);
            let path: Vec<usize> = eval.legs.iter().map(|l| l.task).collect();
            let plans = f.leg_plans(&path);
            (eval.legs, path, plans)
        }
    };
    let results = legs
        .iter()
        .enumerate()
        .map(|(i, leg)| {
            let plan = plans.as_ref().and_then(|p| p.get(i));
            LegResult {
                task: scenario.tasks[leg.task].name.clone(),
                depart: leg.departure.time,
                arrival: plan.map_or(leg.arrival_time, |p| p.arrival_time),
                bid_arrival: bid.legs.get(i).map_or(f64::NAN, |b| b.arrival_time),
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
    (bid, path, results)
}

/// A whole trajectory as a space-time polyline: waiting at `start` from
/// t = 0, each curve by its end points (the planner's curves are straight
/// segments elevated to degree d; a curve that is not is kept as its
/// control polygon), hovering at the last point until `horizon`.
pub fn plan_points(start: [f64; 3], legs: &[LegResult], horizon: f64) -> Vec<[f64; 4]> {
    let mut pts = vec![[start[0], start[1], start[2], 0.0]];
    for c in legs.iter().flat_map(|l| &l.control_points) {
        let (Some(a), Some(b)) = (c.first(), c.last()) else {
            continue;
        };
        let d = (c.len() - 1).max(1) as f64;
        let linear = c.iter().enumerate().all(|(i, p)| {
            (0..4).all(|k| (p[k] - (a[k] + (b[k] - a[k]) * i as f64 / d)).abs() <= 1e-6)
        });
        let keep: &[[f64; 4]] = if linear { &[*a, *b] } else { c };
        for p in keep {
            let last = pts[pts.len() - 1];
            if *p != last && p[3] >= last[3] {
                pts.push(*p);
            }
        }
    }
    let last = pts[pts.len() - 1];
    if horizon > last[3] {
        pts.push([last[0], last[1], last[2], horizon]);
    }
    pts
}

/// The committed trajectory of `agent`'s path: its legs from the scorer
/// (the bid cache, so the arrivals bid are the arrivals flown), or from
/// `flyer` for straight-line bids.
fn commit(
    scenario: &Scenario,
    agent: &CbbaAgent,
    scorer: &mut AnyScorer,
    flyer: Option<&mut StgcsScorer>,
) -> Commit {
    let (bid, path, legs) = flown(scenario, agent, scorer, flyer);
    let declined = (0..scenario.tasks.len())
        .filter_map(|j| agent.declined(scorer, j).map(|d| (j, d)))
        .collect();
    let arrivals: Vec<f64> = legs.iter().map(|l| l.arrival).collect();
    let finish_time = match (path.last(), legs.last()) {
        (Some(&j), Some(l)) => l.arrival + scenario.tasks[j].duration,
        _ => 0.0,
    };
    let points = plan_points(
        scenario.agents[agent.id()].start,
        &legs,
        scenario.mission.horizon,
    );
    if path.len() < bid.path.len() {
        tracing::warn!(
            won = ?bid.path,
            flown = ?path,
            "the path won cannot be flown whole: its later tasks are not served"
        );
    }
    Commit {
        bundle: agent.bundle().to_vec(),
        path,
        arrivals,
        finish_time,
        legs,
        stats: scorer.stats(),
        bundle_stats: agent.bundle_stats(),
        declined,
        points,
    }
}
