//! The verifier catches what it must: collisions with static and moving
//! boxes, speeding, leaving the world, the horizon, missed rendezvous.

mod common;

use stgcs::verify::verify_trajectory;
use stgcs::Target;

/// A block, a box moving along y = 80..90 and a task behind the block.
fn sc() -> scenario::Scenario {
    let extra = testkit::ScenarioToml::tables()
        .building("block", [40.0, 40.0, 0.0], [60.0, 60.0, 10.0])
        .moving_obstacle("mover", [0.0, 80.0, 0.0], [10.0, 90.0, 10.0])
        .velocity([5.0, 0.0, 0.0])
        .task("t", [90.0, 10.0, 5.0], 1.0)
        .to_string();
    common::world(
        [100.0, 100.0, 20.0],
        30.0,
        [10.0, 10.0, 5.0],
        10.0,
        &extra,
        common::PAPER,
    )
}

/// A straight segment as a cubic Bezier.
fn seg(a: [f64; 4], b: [f64; 4]) -> Vec<[f64; 4]> {
    (0..4)
        .map(|i| {
            let u = i as f64 / 3.0;
            [0, 1, 2, 3].map(|k| a[k] + u * (b[k] - a[k]))
        })
        .collect()
}

fn target() -> Target {
    Target {
        position: [90.0, 10.0, 5.0],
        velocity: [0.0; 3],
        window: [0.0, 30.0],
    }
}

#[test]
fn a_clean_trajectory_passes() {
    let c = vec![seg([10.0, 10.0, 5.0, 0.0], [90.0, 10.0, 5.0, 9.0])];
    let r = verify_trajectory(&sc(), 0, &c, &[(target(), 9.0)]);
    assert!(r.ok(), "{:?}", r.violations);
    assert!((r.max_speed_seen - 80.0 / 9.0).abs() < 1e-6);
}

#[test]
fn collisions_speed_bounds_horizon_and_rendezvous_are_caught() {
    let s = sc();
    // Through the static block.
    let r = verify_trajectory(
        &s,
        0,
        &[seg([10.0, 50.0, 5.0, 0.0], [90.0, 50.0, 5.0, 10.0])],
        &[],
    );
    assert!(!r.collision_free && r.speed_ok, "{r:?}");
    // Grazing within the radius (0.3 m from the block's face).
    let r = verify_trajectory(
        &s,
        0,
        &[
            seg([39.7, 10.0, 5.0, 0.0], [39.7, 30.0, 5.0, 5.0]),
            seg([39.7, 30.0, 5.0, 5.0], [39.7, 45.0, 5.0, 8.0]),
        ],
        &[],
    );
    assert!(!r.collision_free && r.min_clearance_m < 0.5);
    // Hit by the mover: it is at x 25..35, y 80..90 at t = 5.
    let r = verify_trajectory(
        &s,
        0,
        &[seg([30.0, 70.0, 5.0, 3.0], [30.0, 85.0, 5.0, 5.0])],
        &[],
    );
    assert!(!r.collision_free, "{:?}", r.violations);
    // Same place after the mover passed: fine.
    let r = verify_trajectory(
        &s,
        0,
        &[seg([30.0, 70.0, 5.0, 10.0], [30.0, 85.0, 5.0, 12.0])],
        &[],
    );
    assert!(r.collision_free, "{:?}", r.violations);
    // Too fast: 80 m in 4 s.
    let r = verify_trajectory(
        &s,
        0,
        &[seg([10.0, 10.0, 5.0, 0.0], [90.0, 10.0, 5.0, 4.0])],
        &[],
    );
    assert!(!r.speed_ok && r.max_speed_seen > 19.0);
    // Out of the world (z below the radius) and past the horizon.
    let r = verify_trajectory(
        &s,
        0,
        &[seg([10.0, 10.0, 0.2, 25.0], [20.0, 10.0, 0.2, 31.0])],
        &[],
    );
    assert!(!r.in_bounds && !r.horizon_ok);
    // Claimed arrival at the wrong time, and outside the window.
    let c = vec![seg([10.0, 10.0, 5.0, 0.0], [90.0, 10.0, 5.0, 9.0])];
    let r = verify_trajectory(&s, 0, &c, &[(target(), 5.0)]);
    assert!(!r.rendezvous_ok);
    let mut t = target();
    t.window = [0.0, 8.0];
    assert!(!verify_trajectory(&s, 0, &c, &[(t, 9.0)]).rendezvous_ok);
    // A moving task must be met where it is at the claimed time.
    let mv = Target {
        position: [80.0, 10.0, 5.0],
        velocity: [1.0, 0.0, 0.0],
        window: [0.0, 30.0],
    };
    assert!(!verify_trajectory(&s, 0, &c, &[(mv, 10.0 - 1.0)]).rendezvous_ok);
    let mv2 = Target {
        position: [81.0, 10.0, 5.0],
        velocity: [1.0, 0.0, 0.0],
        window: [0.0, 30.0],
    };
    assert!(verify_trajectory(&s, 0, &c, &[(mv2, 9.0)]).rendezvous_ok);
    // Curves that do not join.
    let r = verify_trajectory(
        &s,
        0,
        &[
            seg([10.0, 10.0, 5.0, 0.0], [20.0, 10.0, 5.0, 2.0]),
            seg([30.0, 10.0, 5.0, 2.0], [40.0, 10.0, 5.0, 4.0]),
        ],
        &[],
    );
    assert!(!r.speed_ok);
    // Unknown agent id.
    assert!(!verify_trajectory(&s, 5, &c, &[]).ok());
}
