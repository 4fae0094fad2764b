#!/usr/bin/env bash
# compare-bids.sh: the paper's claim measured (issue 27): every world run
# twice through run-mission.sh, with ST-GCS bids and with straight-line bids
# (same world, same seed), then one table and one plot: cbba-report compare.
set -uo pipefail

usage() {
    cat <<'EOF'
Usage: scripts/compare-bids.sh CONFIG... [--out DIR] [--title T] [--timeout S]
                               [--threads N] [--pause S] [--pictures] [--no-build]

For each CONFIG, runs the mission twice through scripts/run-mission.sh: with
`[planner] bids = "stgcs"` (trajectory-aware bids, the paper's method) and
with `bids = "straight-line"` (distance bids; the won bundles are then flown
with ST-GCS trajectories). Each run gets a copy of CONFIG that differs only
in that line (added when missing); the seed and everything else stay the
same. Then `cbba-report compare` writes one row per run: tasks done, mission
duration, total cost, agreement time, wall time and RESULT.

  CONFIG       scenario files (at least one)
  --out DIR    output folder [default: out/compare-bids]:
               DIR/<config>/<bids>/ (run-mission.sh's folder, with
               config.toml, the copy that ran, and run-mission.txt, its
               printout), DIR/compare.md, DIR/compare.csv, DIR/compare.svg
  --title T    title of the plot
  --timeout S  run-mission.sh --timeout [default: 300]
  --threads N  cbba-agent --threads for every agent [default: the agent's]
  --pause S    seconds of rest before each run [default: 3], so one run's
               tail does not load the next
  --pictures   also draw each run's SVGs (run-mission.sh without --no-pictures)
  --no-build   use the release binaries as they are

<config> is the file name without .toml (with -2, -3, ... for repeats).

Exit status: 0 iff every run was ok; 1 otherwise (the table is written
either way); 2 for bad arguments or a config that does not validate.

Environment: CARGO_TARGET_DIR, CARGO (as run-mission.sh).
EOF
}

die() { echo "compare-bids.sh: $*" >&2; exit 2; }

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
CONFIGS=()
OUT="out/compare-bids"
TITLE=""
TIMEOUT=300
THREADS=""
PAUSE=3
PICTURES=0
BUILD=1
is_num() { [[ "$1" =~ ^[0-9]+([.][0-9]+)?$ ]]; }

while [ $# -gt 0 ]; do
    case "$1" in
        -h|--help) usage; exit 0 ;;
        --out) [ $# -ge 2 ] || die "--out needs a folder"; OUT="$2"; shift 2 ;;
        --title) [ $# -ge 2 ] || die "--title needs a text"; TITLE="$2"; shift 2 ;;
        --timeout) [ $# -ge 2 ] || die "--timeout needs seconds"; TIMEOUT="$2"; shift 2 ;;
        --threads) [ $# -ge 2 ] || die "--threads needs a number"; THREADS="$2"; shift 2 ;;
        --pause) [ $# -ge 2 ] || die "--pause needs seconds"; PAUSE="$2"; shift 2 ;;
        --pictures) PICTURES=1; shift ;;
        --no-build) BUILD=0; shift ;;
        -*) die "unknown option $1 (see --help)" ;;
        *) CONFIGS+=("$1"); shift ;;
    esac
done
[ "${#CONFIGS[@]}" -ge 1 ] || die "give at least one CONFIG (see --help)"
is_num "$PAUSE" || die "--pause $PAUSE: not a number of seconds"
is_num "$TIMEOUT" || die "--timeout $TIMEOUT: not a number of seconds"
[ -z "$THREADS" ] || [[ "$THREADS" =~ ^[0-9]+$ ]] || die "--threads $THREADS: not a thread count"
for c in "${CONFIGS[@]}"; do
    [ -f "$c" ] || die "$c: no such scenario file"
done

# shellcheck source=lib/build.sh
. "$ROOT/scripts/lib/build.sh"
release_bins "$ROOT" "$BUILD" compare-bids cbba-agent cbba-report || exit $?
REPORT="$BIN/cbba-report"
mkdir -p "$OUT" || die "$OUT: cannot create the output folder"

# with_bids CONFIG KIND OUTFILE: CONFIG with `bids = "KIND"` in [planner]
# (replacing a bids line there, else added at the end of the section, else
# a [planner] section appended).
with_bids() {
    awk -v kind="$2" '
        function put() { print "bids = \"" kind "\""; done = 1 }
        /^[[:space:]]*\[/ {
            if (in_planner && !done) put()
            in_planner = ($0 ~ /^[[:space:]]*\[planner\][[:space:]]*(#.*)?$/)
            print; next
        }
        in_planner && /^[[:space:]]*bids[[:space:]]*=/ { if (!done) put(); next }
        { print }
        END {
            if (in_planner && !done) put()
            if (!done) { print ""; print "[planner]"; put() }
        }' "$1" >"$3"
}

# Labels, copies and validation, before anything runs.
LABELS=()
declare -A SEEN=()
for c in "${CONFIGS[@]}"; do
    base="$(basename "$c" .toml)"
    n="${SEEN[$base]:-0}"; n=$((n + 1)); SEEN[$base]=$n
    label="$base"; [ "$n" -eq 1 ] || label="$base-$n"
    LABELS+=("$label")
    for kind in stgcs straight-line; do
        dir="$OUT/$label/$kind"
        mkdir -p "$dir" || die "$dir: cannot create"
        with_bids "$c" "$kind" "$dir/config.toml" || die "$c: cannot write $dir/config.toml"
        "$REPORT" info --config "$dir/config.toml" >/dev/null || exit 2
    done
done

RUN_ARGS=(--no-build --quiet --timeout "$TIMEOUT")
[ "$PICTURES" = 1 ] || RUN_ARGS+=(--no-pictures)
[ -z "$THREADS" ] || RUN_ARGS+=(--threads "$THREADS")
RUNS=()
for k in "${!CONFIGS[@]}"; do
    label="${LABELS[$k]}"
    for kind in stgcs straight-line; do
        dir="$OUT/$label/$kind"
        rm -f "$dir/summary.json"
        sleep "$PAUSE"
        "$ROOT/scripts/run-mission.sh" "$dir/config.toml" --out "$dir" "${RUN_ARGS[@]}" \
            >"$dir/run-mission.txt" 2>&1
        rc=$?
        [ "$rc" -ne 130 ] || exit 130
        line="$(grep -E '^RESULT: ' "$dir/run-mission.txt" | tail -n 1)"
        echo "compare-bids.sh: $label, $kind bids: ${line:-no report (exit $rc; see $dir/run-mission.txt)}"
        RUNS+=("$label=$dir")
    done
done

echo
COMPARE_ARGS=(compare --out "$OUT")
[ -z "$TITLE" ] || COMPARE_ARGS+=(--title "$TITLE")
"$REPORT" "${COMPARE_ARGS[@]}" "${RUNS[@]}"
