//! The `stgcs plan` binary: JSON result, export file, exit code 2 on bad input.

use std::process::Command;

fn config(name: &str) -> String {
    format!("{}/../configs/{name}", env!("CARGO_MANIFEST_DIR"))
}

fn run(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_stgcs"))
        .args(args)
        .output()
        .expect("run stgcs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn plan_prints_the_result_and_exports_the_problem() {
    let file = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("stgcs-cli-{}.json", std::process::id()));
    let cfg = config("paper-exp2.toml");
    let (code, out, err) = run(&[
        "plan",
        "--config",
        &cfg,
        "--from",
        "agent:0",
        "--to",
        "task:Southwest",
        "--export",
        file.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "stderr: {err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).expect("one JSON object");
    for k in [
        "status",
        "cost",
        "lower_bound",
        "arrival_time",
        "solve_ms",
        "num_sets",
        "num_edges",
    ] {
        assert!(v.get(k).is_some(), "missing {k} in {v}");
    }
    assert_eq!(v["status"], "solved");
    let cost = v["cost"].as_f64().unwrap();
    assert!(v["lower_bound"].as_f64().unwrap() <= cost + 1e-6);
    let e: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&file).unwrap()).unwrap();
    let _ = std::fs::remove_file(&file);
    assert_eq!(e["format"], "stgcs-problem/1");
    for k in [
        "order",
        "max_speed",
        "min_dt",
        "weights",
        "sets",
        "edges",
        "source",
        "target",
        "options",
        "result",
    ] {
        assert!(e.get(k).is_some(), "export lacks {k}");
    }
    assert_eq!(
        e["sets"].as_array().unwrap().len() as u64,
        v["num_sets"].as_u64().unwrap()
    );
    assert_eq!(
        e["edges"].as_array().unwrap().len() as u64,
        v["num_edges"].as_u64().unwrap()
    );
    assert_eq!(
        e["source"]["point"],
        serde_json::json!([22.0, 154.0, 10.0, 0.0])
    );
    assert_eq!(e["target"]["b_eq"], serde_json::json!([204.6, 204.6, 10.0]));
    assert_eq!(e["result"]["cost"].as_f64().unwrap(), cost);
    // The exported path is a path of the exported graph.
    let path: Vec<u64> = e["result"]["path"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_u64().unwrap())
        .collect();
    let edges: Vec<(u64, u64)> = e["edges"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| (p[0].as_u64().unwrap(), p[1].as_u64().unwrap()))
        .collect();
    for w in path.windows(2) {
        assert!(
            edges.contains(&(w[0], w[1])),
            "path step {w:?} is not an edge"
        );
    }
    let imported = stgcs::import_json(&e).expect("the export imports back");
    assert_eq!(imported.sets.len() as u64, v["num_sets"].as_u64().unwrap());
}

#[test]
fn plan_from_a_task_at_a_departure_time() {
    let cfg = config("paper-exp2.toml");
    let (code, out, err) = run(&[
        "plan",
        "--config",
        &cfg,
        "--from",
        "task:Southwest",
        "--depart",
        "20",
        "--to",
        "task:Northeast",
        "--agent",
        "2",
    ]);
    assert_eq!(code, 0, "stderr: {err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["status"], "solved");
    assert!(v["arrival_time"].as_f64().unwrap() > 20.0);
}

#[test]
fn bad_arguments_exit_2_with_a_message() {
    let cfg = config("paper-exp2.toml");
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec![
                "plan",
                "--config",
                &cfg,
                "--from",
                "agent:0",
                "--to",
                "task:Nowhere",
            ],
            "Nowhere",
        ),
        (
            vec![
                "plan",
                "--config",
                &cfg,
                "--from",
                "agent:7",
                "--to",
                "task:Southwest",
            ],
            "agent:7",
        ),
        (
            vec![
                "plan",
                "--config",
                &cfg,
                "--from",
                "agent:x",
                "--to",
                "task:Southwest",
            ],
            "agent:x",
        ),
        (
            vec![
                "plan",
                "--config",
                &cfg,
                "--from",
                "depot",
                "--to",
                "task:Southwest",
            ],
            "depot",
        ),
        (
            vec![
                "plan",
                "--config",
                &cfg,
                "--from",
                "agent:0",
                "--to",
                "Southwest",
            ],
            "task:NAME",
        ),
        (
            vec![
                "plan",
                "--config",
                &cfg,
                "--from",
                "agent:0",
                "--to",
                "task:Southwest",
                "--depart",
                "-3",
            ],
            "--depart",
        ),
        (
            vec![
                "plan",
                "--config",
                "/nonexistent.toml",
                "--from",
                "agent:0",
                "--to",
                "task:Southwest",
            ],
            "nonexistent",
        ),
        (vec!["plan", "--config", &cfg, "--from", "agent:0"], "--to"),
        (vec!["frobnicate"], "frobnicate"),
    ];
    for (args, needle) in cases {
        let (code, out, err) = run(&args);
        assert_eq!(code, 2, "{args:?}: exit {code}, stdout {out}, stderr {err}");
        assert!(
            err.contains(needle),
            "{args:?}: stderr {err:?} should mention {needle:?}"
        );
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
}
