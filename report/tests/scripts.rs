//! The runner scripts' argument handling (no agents are started: every case
//! here stops before the build). The real runs are in the README's Results section and
//! coordinator-free-tests.

use std::process::Command;

fn script(name: &str, args: &[&str]) -> (i32, String, String) {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../scripts/");
    let out = Command::new("bash")
        .arg(format!("{path}{name}"))
        .args(args)
        .output()
        .expect("bash runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn run_mission_help_and_bad_arguments() {
    let (code, out, _) = script("run-mission.sh", &["--help"]);
    assert_eq!(code, 0);
    for word in [
        "--kill ID@SECONDS",
        "--netem SPEC",
        "--agents-args",
        "free-ports",
        "Exit status",
    ] {
        assert!(out.contains(word), "help lacks {word}");
    }
    let (code, _, err) = script("run-mission.sh", &["/nonexistent/x.toml"]);
    assert_eq!(code, 2);
    assert_eq!(
        err.trim(),
        "run-mission.sh: /nonexistent/x.toml: no such scenario file"
    );
    let (code, _, err) = script("run-mission.sh", &["--kill", "one@2"]);
    assert_eq!(code, 2);
    assert!(err.contains("--kill one@2: expected ID@SECONDS"), "{err}");
    let (code, _, err) = script("run-mission.sh", &["--bogus"]);
    assert_eq!(code, 2);
    assert!(err.contains("unknown option --bogus"), "{err}");
    let (code, _, err) = script("run-mission.sh", &["--timeout", "-3"]);
    assert_eq!(code, 2);
    assert!(err.contains("--timeout -3"), "{err}");
}

#[test]
fn fault_sweep_help_and_bad_arguments() {
    let (code, out, _) = script("fault-sweep.sh", &["--help"]);
    assert_eq!(code, 0);
    assert!(out.contains("sweep.csv") && out.contains("sweep.svg"));
    let (code, _, err) = script("fault-sweep.sh", &["--losses", "0 1.5"]);
    assert_eq!(code, 2);
    assert!(err.contains("1.5 is not a probability"), "{err}");
    let (code, _, err) = script("fault-sweep.sh", &["--seeds", "x"]);
    assert_eq!(code, 2);
    assert!(err.contains("x is not a seed"), "{err}");
}

#[test]
fn scale_bench_help_and_bad_arguments() {
    let (code, out, _) = script("scale-bench.sh", &["--help"]);
    assert_eq!(code, 0);
    for word in [
        "--repeats N",
        "--gen AxT",
        "scale.md",
        "scale.svg",
        "loadavg",
    ] {
        assert!(out.contains(word), "help lacks {word}");
    }
    let (code, _, err) = script("scale-bench.sh", &["--gen", "5by15"]);
    assert_eq!(code, 2);
    assert!(err.contains("--gen 5by15: expected AxT"), "{err}");
    let (code, _, err) = script("scale-bench.sh", &["--repeats", "0"]);
    assert_eq!(code, 2);
    assert!(err.contains("--repeats 0"), "{err}");
    let (code, _, err) = script("scale-bench.sh", &["/nonexistent/x.toml"]);
    assert_eq!(code, 2);
    assert_eq!(
        err.trim(),
        "scale-bench.sh: /nonexistent/x.toml: no such scenario file"
    );
    let (code, _, err) = script("run-mission.sh", &["--threads", "0"]);
    assert_eq!(code, 2);
    assert!(err.contains("--threads 0: not a thread count"), "{err}");
    let (code, out, _) = script("run-mission.sh", &["--help"]);
    assert_eq!(code, 0);
    assert!(out.contains("--threads N"), "{out}");
}
