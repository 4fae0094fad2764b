#!/usr/bin/env bash
# fault-sweep.sh: run a mission over a grid of message loss x delay x seeds
# and chart how long consensus takes.
set -uo pipefail

usage() {
    cat <<'EOF'
Usage: scripts/fault-sweep.sh [CONFIG] [--out DIR] [--losses "L..."] [--delays "MS..."]
                              [--seeds "S..."] [--timeout S] [--insecure] [--no-build]

Runs scripts/run-mission.sh once per (loss, delay, seed), every agent with
`--netem loss=L,delay=MSms`, and the mission seed set to S in a copy of CONFIG
(the seed drives netem's per-link random streams, so each seed drops other
messages). Then `cbba-report sweep` writes

  DIR/sweep.csv   one row per run: loss, delay_ms, seed, converged (every
                  agent finished with status done), agreed, complete, ok (the
                  run-mission verdict), convergence_time_s (latest agent's
                  last state change), agreement_time_s (latest agent's
                  "every agent converged" log line: when the team knew),
                  messages sent/received, netem drops,
                  tasks completed, wall time, reason if not ok
  DIR/sweep.svg   convergence time against loss, one line per delay (means
                  over converged runs, dots per run, red crosses for runs
                  that did not converge)

and prints the grid of means. Each run's folder DIR/loss<L>_delay<D>_seed<S>/
keeps its summary.json, agent logs and run.txt (the run's printed table).

  CONFIG      scenario [default: configs/paper-exp2.toml]
  --out DIR   [default: out/<mission>-sweep/]
  --losses    [default: "0 0.1 0.3 0.5"]
  --delays    milliseconds [default: "0 50 200"]
  --seeds     [default: "1 2 3"]
  --timeout S per-agent agreement timeout [default: 60]
  --insecure  plain TCP without authentication (run-mission.sh --insecure);
              by default every run gets fresh mission keys and mTLS
  --no-build  use the release binaries as they are

Exit status: 0 when the sweep ran (runs that fail are data, in the CSV);
2 for bad arguments.
EOF
}

die() { echo "fault-sweep.sh: $*" >&2; exit 2; }

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
SECURITY=()
CONFIG=""
OUT=""
LOSSES="0 0.1 0.3 0.5"
DELAYS="0 50 200"
SEEDS="1 2 3"
TIMEOUT=60
BUILD=1
while [ $# -gt 0 ]; do
    case "$1" in
        -h|--help) usage; exit 0 ;;
        --out) [ $# -ge 2 ] || die "--out needs a folder"; OUT="$2"; shift 2 ;;
        --losses) [ $# -ge 2 ] || die "--losses needs values"; LOSSES="$2"; shift 2 ;;
        --delays) [ $# -ge 2 ] || die "--delays needs values"; DELAYS="$2"; shift 2 ;;
        --seeds) [ $# -ge 2 ] || die "--seeds needs values"; SEEDS="$2"; shift 2 ;;
        --timeout) [ $# -ge 2 ] || die "--timeout needs seconds"; TIMEOUT="$2"; shift 2 ;;
        --insecure) SECURITY=(--insecure); shift ;;
        --no-build) BUILD=0; shift ;;
        -*) die "unknown option $1 (see --help)" ;;
        *) [ -z "$CONFIG" ] || die "one CONFIG only"; CONFIG="$1"; shift ;;
    esac
done
[ -n "$CONFIG" ] || CONFIG="$ROOT/configs/paper-exp2.toml"
[ -f "$CONFIG" ] || die "$CONFIG: no such scenario file"
for l in $LOSSES; do [[ "$l" =~ ^(0([.][0-9]+)?|1([.]0+)?)$ ]] || die "--losses: $l is not a probability in [0, 1]"; done
for d in $DELAYS; do [[ "$d" =~ ^[0-9]+([.][0-9]+)?$ ]] || die "--delays: $d is not milliseconds"; done
for s in $SEEDS; do [[ "$s" =~ ^[0-9]+$ ]] || die "--seeds: $s is not a seed"; done

# shellcheck source=lib/build.sh
. "$ROOT/scripts/lib/build.sh"
release_bins "$ROOT" "$BUILD" fault-sweep cbba-report || exit $?
REPORT="$BIN/cbba-report"
INFO="$("$REPORT" info --config "$CONFIG")" || exit 2
MISSION="$(sed -n 's/^mission=//p' <<<"$INFO")"
[ -n "$OUT" ] || OUT="out/$MISSION-sweep"
mkdir -p "$OUT/configs" || die "$OUT: cannot create the output folder"

total=0
for _ in $LOSSES; do for _ in $DELAYS; do for _ in $SEEDS; do total=$((total + 1)); done; done; done
echo "fault-sweep.sh: $MISSION, $total runs into $OUT"
k=0
RUNS=()
for s in $SEEDS; do
    cfg="$OUT/configs/seed$s.toml"
    # Replace the first `seed =` line (the [mission] one) only.
    awk -v s="$s" '!done && /^[[:space:]]*seed[[:space:]]*=/ { print "seed = " s; done = 1; next } { print }' \
        "$CONFIG" >"$cfg"
    grep -q "^seed = $s\$" "$cfg" || die "$CONFIG: no [mission] seed line to vary"
    for l in $LOSSES; do
        for d in $DELAYS; do
            k=$((k + 1))
            run="$OUT/loss${l}_delay${d}_seed${s}"
            mkdir -p "$run"
            t0="$(date +%s.%N)"
            "$ROOT/scripts/run-mission.sh" "$cfg" --out "$run" --netem "loss=$l,delay=${d}ms" \
                --timeout "$TIMEOUT" "${SECURITY[@]+"${SECURITY[@]}"}" --no-build --no-pictures --quiet \
                >"$run/run.txt" 2>&1
            rc=$?
            t1="$(date +%s.%N)"
            verdict="$(grep -E '^RESULT:' "$run/run.txt" | tail -n 1)"
            [ -n "$verdict" ] || verdict="$(tail -n 1 "$run/run.txt")"
            printf '[%2d/%d] loss %-4s delay %-4s seed %-2s rc %d %5.1fs  %s\n' \
                "$k" "$total" "$l" "$d" "$s" "$rc" "$(awk -v a="$t0" -v b="$t1" 'BEGIN{print b - a}')" "$verdict"
            RUNS+=("$run")
        done
    done
done
"$REPORT" sweep --out "$OUT" --title "$MISSION: convergence time vs loss and delay" "${RUNS[@]}"
