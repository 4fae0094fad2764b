use super::*;
use crate::StraightLineScorer;

fn task(name: &str, x: f64, reward: f64) -> scenario::Task {
    scenario::Task {
        name: name.into(),
        position: [x, 0.0, 0.0],
        velocity: [0.0; 3],
        window: Some([0.0, 1000.0]),
        reward,
        duration: 0.0,
    }
}

fn time_only() -> scenario::Weights {
    scenario::Weights {
        time: 1.0,
        distance: 0.0,
        smooth: 0.0,
    }
}

fn agent(
    id: usize,
    n: usize,
    tasks: &[scenario::Task],
    capacity: usize,
    warping: bool,
) -> CbbaAgent {
    CbbaAgent::new(CbbaConfig {
        id,
        n_agents: n,
        capacity,
        rewards: tasks.iter().map(|t| t.reward).collect(),
        bid_warping: warping,
        bundle: Default::default(),
    })
    .unwrap()
}

fn msg(sender: usize, counter: u64, y: &[f64], z: &[Option<usize>], s: &[u64]) -> CbbaMessage {
    CbbaMessage {
        sender,
        counter,
        y: y.to_vec(),
        z: z.to_vec(),
        s: s.to_vec(),
    }
}

#[test]
fn release_drops_outbid_task_and_everything_after() {
    let mut a = agent(1, 3, &vec![task("a", 1.0, 1.0); 5], 4, true);
    a.force(
        &[3, 1, 4],
        &[0.0, 5.0, 0.0, 9.0, 4.0],
        &[None, Some(1), None, Some(1), Some(1)],
    );
    // Agent 2 outbids us on task 1 (position 1 of the bundle).
    a.z[1] = Some(2);
    a.y[1] = 7.0;
    a.release();
    assert_eq!(a.bundle(), &[3]);
    assert_eq!(a.path(), &[3]);
    assert_eq!(
        (a.y[1], a.z[1]),
        (7.0, Some(2)),
        "outbid task keeps the new winner"
    );
    assert_eq!((a.y[4], a.z[4]), (0.0, None), "later task reset");
    assert_eq!((a.y[3], a.z[3]), (9.0, Some(1)), "earlier task kept");
}

#[test]
fn release_keeps_later_tasks_someone_else_already_won() {
    let mut a = agent(0, 3, &vec![task("a", 1.0, 1.0); 3], 3, true);
    a.force(&[0, 1, 2], &[5.0, 4.0, 3.0], &[Some(0), Some(0), Some(0)]);
    a.path = vec![2, 0, 1];
    (a.y[0], a.z[0]) = (0.0, None); // reset on the first position
    (a.y[2], a.z[2]) = (6.0, Some(2)); // and a later one outbid too
    a.release();
    assert!(a.bundle().is_empty() && a.path().is_empty());
    assert_eq!((a.y[1], a.z[1]), (0.0, None));
    assert_eq!((a.y[2], a.z[2]), (6.0, Some(2)), "not ours: left as is");
    assert_eq!((a.y[0], a.z[0]), (0.0, None));
}

#[test]
fn release_without_outbid_changes_nothing() {
    let mut a = agent(0, 2, &vec![task("a", 1.0, 1.0); 2], 2, true);
    a.force(&[1, 0], &[3.0, 4.0], &[Some(0), Some(0)]);
    let before = a.clone();
    a.release();
    assert_eq!(a.bundle(), before.bundle());
    assert_eq!(a.y(), before.y());
}

#[test]
fn release_all_gives_up_everything_held_and_only_that() {
    let mut a = agent(1, 3, &vec![task("a", 1.0, 1.0); 4], 4, true);
    a.force(
        &[3, 1],
        &[2.0, 5.0, 0.0, 9.0],
        &[Some(0), Some(1), None, Some(1)],
    );
    assert!(a.release_all());
    assert!(a.bundle().is_empty() && a.path().is_empty());
    assert_eq!(a.z(), &[Some(0), None, None, None], "others' wins kept");
    assert_eq!(a.y(), &[2.0, 0.0, 0.0, 0.0]);
    assert!(!a.release_all(), "nothing left to give up");
}

#[test]
fn greedy_insertion_marginal_scores_and_best_index() {
    // Agent at 0, v = 10, time cost only. Tasks at 100 and 50 (rewards 100).
    let tasks = [task("far", 100.0, 100.0), task("near", 50.0, 100.0)];
    let mut sc = StraightLineScorer::new([0.0; 3], 10.0, time_only(), &tasks).unwrap();
    let mut a = agent(0, 1, &tasks, 2, false);
    assert!(a.build_bundle(&mut sc));
    // First: near (100 - 5 = 95) beats far (90). Then far: appended after
    // near costs 5 more (Δ = 95); before near it would cost 10 + 5 - 5 (Δ = 90).
    assert_eq!(a.bundle(), &[1, 0]);
    assert_eq!(a.path(), &[1, 0]);
    assert_eq!(a.y(), &[95.0, 95.0]);
    assert_eq!(a.z(), &[Some(0), Some(0)]);
    assert!(!a.build_bundle(&mut sc), "at capacity: nothing more");
}

#[test]
fn insertion_in_the_middle() {
    // Path [0 -> 100]; a task at 50 goes between start and 100 at no extra cost.
    let tasks = [task("far", 100.0, 10.0), task("mid", 50.0, 1.0)];
    let mut sc = StraightLineScorer::new([0.0; 3], 10.0, time_only(), &tasks).unwrap();
    let mut a = agent(0, 1, &tasks, 2, false);
    a.build_bundle(&mut sc);
    // far: 10 - 10 = 0 → not winnable (bids must be > 0); mid: 1 - 5 < 0.
    assert!(a.bundle().is_empty());
    let tasks = [task("far", 100.0, 20.0), task("mid", 50.0, 1.0)];
    let mut sc = StraightLineScorer::new([0.0; 3], 10.0, time_only(), &tasks).unwrap();
    let mut a = agent(0, 1, &tasks, 2, false);
    a.build_bundle(&mut sc);
    assert_eq!(a.bundle(), &[0, 1]);
    assert_eq!(a.path(), &[1, 0], "mid inserted at index 0");
    assert_eq!(a.y(), &[10.0, 1.0]);
}

#[test]
fn bid_warping_caps_later_bids() {
    // far (100, bid 90) is taken before... no: near first. Use a geometry
    // where the second task's marginal gain exceeds the first bid.
    let tasks = [task("a", 100.0, 100.0), task("b", 110.0, 100.0)];
    for (warp, want_b) in [(true, 90.0), (false, 99.0)] {
        let mut sc = StraightLineScorer::new([0.0; 3], 10.0, time_only(), &tasks).unwrap();
        let mut a = agent(0, 1, &tasks, 2, warp);
        a.build_bundle(&mut sc);
        assert_eq!(a.bundle(), &[0, 1]);
        assert_eq!(a.y()[0], 90.0);
        assert_eq!(a.y()[1], want_b, "warping {warp}");
    }
}

#[test]
fn ties_go_to_the_lower_agent_id() {
    let tasks = [task("a", 50.0, 100.0)]; // bid 95
    let mut sc = StraightLineScorer::new([0.0; 3], 10.0, time_only(), &tasks).unwrap();
    // We are agent 1; agent 0 already holds it at 95: a tie we lose.
    let mut a = agent(1, 3, &tasks, 1, true);
    (a.y[0], a.z[0]) = (95.0, Some(0));
    assert!(!a.build_bundle(&mut sc));
    // Agent 2 holds it at 95: the tie is ours.
    (a.y[0], a.z[0]) = (95.0, Some(2));
    assert!(a.build_bundle(&mut sc));
    assert_eq!(a.z()[0], Some(1));
    // Anyone holding it higher keeps it.
    let mut b = agent(0, 3, &tasks, 1, true);
    (b.y[0], b.z[0]) = (95.5, Some(2));
    assert!(!b.build_bundle(&mut sc));
}

#[test]
fn infeasible_tasks_are_never_bid_on() {
    let mut t = task("late", 1000.0, 1e6);
    t.window = Some([0.0, 5.0]); // 100 s away at 10 m/s
    let tasks = [t, task("ok", 10.0, 10.0)];
    let mut sc = StraightLineScorer::new([0.0; 3], 10.0, time_only(), &tasks).unwrap();
    let mut a = agent(0, 1, &tasks, 2, true);
    a.build_bundle(&mut sc);
    assert_eq!(a.bundle(), &[1]);
    assert_eq!(a.z()[0], None);
}

/// An agent with room says why it leaves an unassigned task alone: no
/// insertion is feasible (out of reach in its window), or none scores
/// above zero (reward below the cost); a task it could bid on, one it
/// holds, and any task once its bundle is full get no reason.
#[test]
fn an_agent_with_room_says_why_it_declines_a_task() {
    let mut late = task("late", 1000.0, 1e6);
    late.window = Some([0.0, 5.0]); // 100 s away at 10 m/s
    let tasks = [late, task("ok", 10.0, 10.0), task("poor", 500.0, 20.0)];
    let mut sc = StraightLineScorer::new([0.0; 3], 10.0, time_only(), &tasks).unwrap();
    let mut a = agent(0, 1, &tasks, 3, false);
    assert_eq!(a.declined(&mut sc, 1), None);
    a.build_bundle(&mut sc);
    assert_eq!(a.bundle(), &[1]);
    assert_eq!(a.declined(&mut sc, 0), Some(Declined::NoFeasibleInsertion));
    assert_eq!(a.declined(&mut sc, 2), Some(Declined::NoPositiveScore));
    assert_eq!(a.declined(&mut sc, 1), None);
    let mut full = agent(0, 1, &tasks, 1, false);
    full.build_bundle(&mut sc);
    assert_eq!(full.declined(&mut sc, 0), None);
    // Without a cost bound every insertion is planned: "late" is then
    // proven infeasible, not merely unprofitable.
    struct NoBound(StraightLineScorer);
    impl Scorer for NoBound {
        fn start(&self) -> Departure {
            self.0.start()
        }
        fn n_tasks(&self) -> usize {
            self.0.n_tasks()
        }
        fn leg(&mut self, from: &Departure, task: usize) -> Option<crate::Leg> {
            self.0.leg(from, task)
        }
        fn stats(&self) -> crate::ScorerStats {
            self.0.stats()
        }
    }
    let mut nb = NoBound(sc);
    assert_eq!(a.declined(&mut nb, 0), Some(Declined::NoFeasibleInsertion));
    assert_eq!(a.declined(&mut nb, 2), Some(Declined::NoPositiveScore));
}

#[test]
fn inserting_before_a_windowed_task_that_would_then_be_missed_is_rejected() {
    // Task w at 100 must be met by t = 10 exactly reachable directly; a
    // detour via a task at -50 first makes it late, so that insertion is
    // infeasible and the other order is used.
    let mut w = task("w", 100.0, 100.0);
    w.window = Some([0.0, 10.0]);
    let tasks = [w, task("back", -50.0, 100.0)];
    let mut sc = StraightLineScorer::new([0.0; 3], 10.0, time_only(), &tasks).unwrap();
    let mut a = agent(0, 1, &tasks, 2, false);
    a.build_bundle(&mut sc);
    // back first (95 > 90); then w: before back → w at 10 (ok) then back
    // at 25: cost 10 + 15 = 25 vs 5: Δ = 100 - 20 = 80; after back: w late.
    assert_eq!(a.bundle(), &[1, 0]);
    assert_eq!(a.path(), &[0, 1]);
    assert_eq!(a.y()[0], 80.0);
    let c = a.committed(&mut sc);
    assert!(c.feasible);
    assert_eq!(c.arrivals, vec![10.0, 25.0]);
    assert_eq!(c.finish_time(), 25.0);
    assert_eq!(c.arrival_at(1), Some(25.0));
    assert_eq!(crate::mission_duration(&[c]), 25.0);
}

#[test]
fn message_counter_and_stamps() {
    let tasks = [task("a", 1.0, 1.0)];
    let mut a = agent(2, 3, &tasks, 1, true);
    a.set_counter_floor(1_000_000 << 20);
    let m = a.message();
    assert_eq!(m.counter, (1_000_000 << 20) + 1);
    assert_eq!(m.s, vec![0, 0, m.counter]);
    assert_eq!(m.validate(3, 1), Ok(()));
    let m2 = a.message();
    assert_eq!(m2.counter, m.counter + 1);
    a.set_counter_floor(5); // lower floors do nothing
    assert_eq!(a.counter(), m2.counter);
}

#[test]
fn consensus_updates_releases_and_merges_stamps() {
    let tasks = [task("a", 10.0, 100.0), task("b", 20.0, 100.0)];
    let mut a = agent(0, 3, &tasks, 2, true);
    a.force(&[0, 1], &[50.0, 40.0], &[Some(0), Some(0)]);
    // Agent 1 bids more on task 0 and relays agent 2's stamp 9.
    let m = msg(1, 4, &[60.0, 0.0], &[Some(1), None], &[0, 4, 9]);
    assert!(a.handle_message(&m));
    assert_eq!(a.z(), &[Some(1), None]);
    assert_eq!(a.y(), &[60.0, 0.0]);
    assert!(a.bundle().is_empty());
    assert_eq!(a.timestamps(), &[0, 4, 9]);
    // The same message again, and an older one, are ignored.
    assert!(!a.handle_message(&m));
    let old = msg(1, 3, &[0.0, 0.0], &[None, None], &[0, 3, 0]);
    assert!(!a.handle_message(&old));
    assert_eq!(a.z(), &[Some(1), None]);
    // Malformed and own messages are ignored.
    let bad = msg(1, 10, &[f64::NAN, 0.0], &[Some(1), None], &[0, 10, 0]);
    assert!(!a.handle_message(&bad));
    let own = msg(0, 10, &[0.0, 0.0], &[None, None], &[10, 0, 0]);
    assert!(!a.handle_message(&own));
    assert_eq!(a.z(), &[Some(1), None]);
}

#[test]
fn peers_remembering_a_later_counter_lift_ours() {
    let tasks = [task("a", 10.0, 100.0)];
    let mut a = agent(0, 2, &tasks, 1, true);
    let m = msg(1, 4, &[0.0], &[None], &[77, 4]);
    a.handle_message(&m);
    assert_eq!(a.message().counter, 78);
}

#[test]
fn dead_agents_lose_their_tasks_and_cannot_be_resurrected_by_relays() {
    let tasks = [task("a", 10.0, 100.0), task("b", 20.0, 100.0)];
    let mut a = agent(0, 3, &tasks, 2, true);
    (a.y[1], a.z[1]) = (70.0, Some(2));
    assert!(a.mark_dead(2));
    assert_eq!((a.y[1], a.z[1]), (0.0, None));
    assert!(a.is_dead(2));
    // Agent 1 relays a stale view where 2 still wins task 1 (with newer
    // stamps for 2): treated as no winner.
    let m = msg(1, 5, &[0.0, 70.0], &[None, Some(2)], &[0, 5, 30]);
    a.handle_message(&m);
    assert_eq!(a.z()[1], None);
    // Messages from the dead agent itself are ignored.
    let from_dead = msg(2, 31, &[0.0, 70.0], &[None, Some(2)], &[0, 0, 31]);
    assert!(!a.handle_message(&from_dead));
    // The task is free to bid on again.
    let mut sc = StraightLineScorer::new([0.0; 3], 10.0, time_only(), &tasks).unwrap();
    a.build_bundle(&mut sc);
    assert_eq!(a.z(), &[Some(0), Some(0)]);
    // Back alive: its word counts again.
    a.mark_alive(2);
    let m = msg(2, 40, &[0.0, 99.5], &[None, Some(2)], &[0, 0, 40]);
    assert!(a.handle_message(&m));
    assert_eq!(a.z()[1], Some(2));
    assert!(!a.mark_dead(0), "never marks itself dead");
}

#[test]
fn config_validation() {
    assert!(CbbaAgent::new(CbbaConfig {
        id: 3,
        n_agents: 3,
        capacity: 1,
        rewards: vec![],
        bid_warping: true,
        bundle: Default::default(),
    })
    .is_err());
    assert!(CbbaAgent::new(CbbaConfig {
        id: 0,
        n_agents: 1,
        capacity: 1,
        rewards: vec![f64::NAN],
        bid_warping: true,
        bundle: Default::default(),
    })
    .is_err());
    for threads in [0, 257] {
        let err = CbbaAgent::new(CbbaConfig {
            id: 0,
            n_agents: 1,
            capacity: 1,
            rewards: vec![1.0],
            bid_warping: true,
            bundle: BundleSettings {
                threads,
                ..Default::default()
            },
        })
        .unwrap_err();
        assert!(err.to_string().contains("bundle threads"), "{err}");
    }
}

mod props {
    use super::*;
    use proptest::prelude::*;

    const N: usize = 4;
    const M: usize = 6;

    /// A winner/bid pair per task; `Some(N)` stands for "no winner".
    fn entries() -> impl Strategy<Value = Vec<(usize, u8)>> {
        proptest::collection::vec((0..=N, 1u8..6), M)
    }

    fn stamps() -> impl Strategy<Value = Vec<u64>> {
        proptest::collection::vec(0u64..6, N)
    }

    fn view(e: &[(usize, u8)]) -> (Vec<f64>, Vec<Option<usize>>) {
        e.iter()
            .map(|&(w, b)| {
                if w == N {
                    (0.0, None)
                } else {
                    (b as f64, Some(w))
                }
            })
            .unzip()
    }

    proptest! {
        /// Whatever arrives, consensus + release keep the state well formed:
        /// z = me ⇔ in the bundle, the bundle only shrinks to a prefix,
        /// stamps only grow, and "no winner ⇔ bid 0" holds.
        #[test]
        fn consensus_keeps_the_state_well_formed(
            me in 0..N, sender in 0..N, mine in entries(), theirs in entries(),
            s_me in stamps(), s_k in stamps(), order in Just((0..M).collect::<Vec<usize>>()).prop_shuffle(),
        ) {
            prop_assume!(me != sender);
            let mut a = agent(me, N, &vec![task("t", 1.0, 1.0); M], M, true);
            let (y, z) = view(&mine);
            // Bundle: my tasks in a random selection order.
            let bundle: Vec<usize> = order.iter().copied().filter(|&j| z[j] == Some(me)).collect();
            a.force(&bundle, &y, &z);
            a.s = s_me.clone();
            let (ky, kz) = view(&theirs);
            let mut ks = s_k.clone();
            ks[sender] = 10; // counter
            let m = msg(sender, 10, &ky, &kz, &ks);
            let old_bundle = a.bundle().to_vec();
            a.handle_message(&m);
            for j in 0..M {
                prop_assert_eq!(a.z()[j] == Some(me), a.bundle().contains(&j));
                prop_assert_eq!(a.z()[j].is_none(), a.y()[j] == 0.0);
            }
            prop_assert!(old_bundle.starts_with(a.bundle()));
            for (k, &before) in s_me.iter().enumerate() {
                if k != me {
                    prop_assert!(a.timestamps()[k] >= before);
                }
            }
            prop_assert_eq!(a.timestamps()[sender], 10);
        }
    }
}
