//! `stgcs-problem/1` export/import.

mod gcs_common;

use gcs_common::*;
use stgcs::{export_json, import_json, import_result, GCS_FORMAT};

#[test]
fn export_round_trips_with_spec_field_names() {
    let p = grid_problem(3, 3, 10.0, &[(1, 1)], [5.0, 5.0, 5.0], [25.0, 22.0, 4.0]);
    let r = solve(&p);
    let v = export_json(&p, &r);
    assert_eq!(v["format"], GCS_FORMAT);
    assert_eq!(GCS_FORMAT, "stgcs-problem/1");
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
        assert!(v.get(k).is_some(), "missing {k}");
    }
    assert!(v["sets"][0]["A"][0].as_array().unwrap().len() == 4);
    assert!(v["sets"][0]["b"].is_array());
    assert_eq!(v["edges"][0].as_array().unwrap().len(), 2);
    for k in ["A", "b", "A_eq", "b_eq", "sets"] {
        assert!(v["target"].get(k).is_some(), "target.{k}");
    }
    assert!(v["weights"]["time"].is_number() && v["weights"]["smooth"].is_number());
    assert_eq!(v["result"]["status"], "solved");
    for k in [
        "cost",
        "lower_bound",
        "path",
        "control_points",
        "solve_ms",
        "relaxation_ms",
        "rounding_ms",
        "num_sets",
        "num_edges",
    ] {
        assert!(v["result"].get(k).is_some(), "result.{k}");
    }
    // Through text and back.
    let text = serde_json::to_string_pretty(&v).unwrap();
    let back: serde_json::Value = serde_json::from_str(&text).unwrap();
    let q = import_json(&back).unwrap();
    assert_eq!(p, q);
    let r2 = import_result(&back).unwrap().unwrap();
    assert_eq!(r, r2);
    // Solving the imported problem gives the same bits.
    let r3 = solve(&q);
    assert_eq!(r3.cost.to_bits(), r.cost.to_bits());
}

#[test]
fn infeasible_result_exports_nulls_and_reads_back() {
    let mut p = grid_problem(3, 1, 10.0, &[], [5.0, 5.0, 5.0], [25.0, 5.0, 5.0]);
    p.edges.clear();
    let r = solve(&p);
    let v = export_json(&p, &r);
    assert!(v["result"]["cost"].is_null());
    assert_eq!(v["result"]["status"], "infeasible");
    let r2 = import_result(&v).unwrap().unwrap();
    assert!(r2.cost.is_infinite() && r2.cost > 0.0);
    assert!(r2.lower_bound.is_infinite() && r2.lower_bound < 0.0);
}

#[test]
fn import_names_the_bad_field() {
    let p = grid_problem(2, 1, 10.0, &[], [5.0, 5.0, 5.0], [15.0, 5.0, 5.0]);
    let r = solve(&p);
    let good = export_json(&p, &r);

    let mut v = good.clone();
    v["format"] = "stgcs-problem/2".into();
    assert!(import_json(&v).unwrap_err().contains("format"));

    let mut v = good.clone();
    v["edges"][0][1] = 9.into();
    let e = import_json(&v).unwrap_err();
    assert!(e.contains("edges[0]"), "{e}");

    let mut v = good.clone();
    v["sets"][1]["b"].as_array_mut().unwrap().pop();
    let e = import_json(&v).unwrap_err();
    assert!(e.contains("sets[1]"), "{e}");

    let mut v = good.clone();
    v["max_speed"] = (-1.0).into();
    assert!(import_json(&v).unwrap_err().contains("max_speed"));

    let mut v = good.clone();
    v["target"]["bogus"] = 1.into();
    assert!(import_json(&v).unwrap_err().contains("bogus"));

    let mut v = good;
    v["sets"][0]["A"][0] = serde_json::json!([1, 0, 0]);
    assert!(import_json(&v).is_err());
}
