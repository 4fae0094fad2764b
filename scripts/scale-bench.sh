#!/usr/bin/env bash
# scale-bench.sh: end-to-end missions of growing size through run-mission.sh
# (one OS process per agent, zenoh on 127.0.0.1), repeated, then one table
# of what they cost: cbba-report scale.
set -uo pipefail

usage() {
    cat <<'EOF'
Usage: scripts/scale-bench.sh [CONFIG...] [--gen AxT[:SEED]]... [--repeats N]
                              [--out DIR] [--svg FILE] [--threads N] [--timeout S]
                              [--pause S] [--no-build]

Runs every scenario through scripts/run-mission.sh, REPEATS times each
(round robin, so a change of machine load touches every size alike), and
prints for each run and, as medians, for each mission: leg solves, cache
hits, pruned / candidate insertions of bundle building, first-bundle time
per agent (median and slowest), messages sent, agreement time (when the last
agent knew the team agreed), wall time (launch to last exit) and the
outcome (every agent done, agreed, conflict-free, verified, tasks assigned).
Every figure comes from the agents' result files (via summary.json), none
from logs.

  CONFIG         scenario files [default: configs/paper-exp2.toml, a
                 generated 5x15 city (--gen 5x15:3), configs/city-10x30.toml,
                 configs/city-20x60.toml]
  --gen AxT[:S]  also a city made by `cbba-scenario gen --agents A --tasks T
                 --seed S` (S default 1), written to DIR/configs/ (repeatable)
  --repeats N    runs per scenario [default: 3]; the tables quote medians
  --out DIR      output folder [default: out/scale-bench]: DIR/<mission>/run-<k>/
                 (run-mission.sh's folder, with its printout run-mission.txt
                 and loadavg, /proc/loadavg at launch), DIR/scale.csv (every
                 run), DIR/scale.md (medians, the README table), DIR/scale.svg
  --svg FILE     write the plot there instead of DIR/scale.svg
  --threads N    cbba-agent --threads for every agent [default: the agent's,
                 the cores shared among the scenario's agents]
  --timeout S    run-mission.sh --timeout [default: 300]
  --pause S      seconds of rest before each run [default: 5], so one run's
                 tail does not load the next
  --no-build     use the release binaries as they are

The machine's load matters (every agent is a process on the same cores): each
run records the 1-minute load average at launch (a lagging figure: it still
carries the previous run for a while), and the tables show it.

Exit status: 0 iff every run was ok; 1 otherwise; 2 for bad arguments.

Environment: CARGO_TARGET_DIR, CARGO (as run-mission.sh).
EOF
}

die() { echo "scale-bench.sh: $*" >&2; exit 2; }

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
CONFIGS=()
GENS=()
REPEATS=3
OUT="out/scale-bench"
SVG=""
THREADS=""
TIMEOUT=300
PAUSE=5
BUILD=1
is_num() { [[ "$1" =~ ^[0-9]+([.][0-9]+)?$ ]]; }

while [ $# -gt 0 ]; do
    case "$1" in
        -h|--help) usage; exit 0 ;;
        --gen) [ $# -ge 2 ] || die "--gen needs AxT[:SEED]"; GENS+=("$2"); shift 2 ;;
        --repeats) [ $# -ge 2 ] || die "--repeats needs a number"; REPEATS="$2"; shift 2 ;;
        --out) [ $# -ge 2 ] || die "--out needs a folder"; OUT="$2"; shift 2 ;;
        --svg) [ $# -ge 2 ] || die "--svg needs a file"; SVG="$2"; shift 2 ;;
        --threads) [ $# -ge 2 ] || die "--threads needs a number"; THREADS="$2"; shift 2 ;;
        --timeout) [ $# -ge 2 ] || die "--timeout needs seconds"; TIMEOUT="$2"; shift 2 ;;
        --pause) [ $# -ge 2 ] || die "--pause needs seconds"; PAUSE="$2"; shift 2 ;;
        --no-build) BUILD=0; shift ;;
        -*) die "unknown option $1 (see --help)" ;;
        *) CONFIGS+=("$1"); shift ;;
    esac
done
[[ "$REPEATS" =~ ^[0-9]+$ ]] && [ "$REPEATS" -ge 1 ] || die "--repeats $REPEATS: not a positive whole number"
is_num "$PAUSE" || die "--pause $PAUSE: not a number of seconds"
is_num "$TIMEOUT" || die "--timeout $TIMEOUT: not a number of seconds"
[ -z "$THREADS" ] || [[ "$THREADS" =~ ^[0-9]+$ ]] || die "--threads $THREADS: not a thread count"
for g in "${GENS[@]+"${GENS[@]}"}"; do
    [[ "$g" =~ ^[0-9]+x[0-9]+(:[0-9]+)?$ ]] || die "--gen $g: expected AxT or AxT:SEED, e.g. 5x15:3"
done
for c in "${CONFIGS[@]+"${CONFIGS[@]}"}"; do
    [ -f "$c" ] || die "$c: no such scenario file"
done
if [ "${#CONFIGS[@]}" -eq 0 ] && [ "${#GENS[@]}" -eq 0 ]; then
    CONFIGS=("$ROOT/configs/paper-exp2.toml" "$ROOT/configs/city-10x30.toml" "$ROOT/configs/city-20x60.toml")
    GENS=("5x15:3")
fi

# shellcheck source=lib/build.sh
. "$ROOT/scripts/lib/build.sh"
release_bins "$ROOT" "$BUILD" scale-bench cbba-report || exit $?
REPORT="$BIN/cbba-report"
GEN="$BIN/cbba-scenario"
mkdir -p "$OUT/configs" || die "$OUT: cannot create the output folder"

# Generated cities: written once, then run like any other scenario.
for g in "${GENS[@]+"${GENS[@]}"}"; do
    [[ "$g" =~ ^([0-9]+)x([0-9]+)(:([0-9]+))?$ ]]
    a="${BASH_REMATCH[1]}"; t="${BASH_REMATCH[2]}"; s="${BASH_REMATCH[4]:-1}"
    [ -x "$GEN" ] || die "$GEN: not built (run without --no-build)"
    f="$OUT/configs/city-${a}x${t}-s${s}.toml"
    "$GEN" gen --agents "$a" --tasks "$t" --seed "$s" --out "$f" >/dev/null \
        || die "cbba-scenario gen --agents $a --tasks $t --seed $s failed"
    echo "scale-bench.sh: generated $f ($(grep -m1 '^# Reachability' "$f" | sed 's/^# //'))"
    CONFIGS+=("$f")
done

# Mission names (and validation, before anything runs).
NAMES=()
for c in "${CONFIGS[@]}"; do
    info="$("$REPORT" info --config "$c")" || exit 2
    NAMES+=("$(sed -n 's/^mission=//p' <<<"$info")")
done

RUN_ARGS=(--no-build --no-pictures --quiet --timeout "$TIMEOUT")
[ -z "$THREADS" ] || RUN_ARGS+=(--threads "$THREADS")
DIRS=()
for ((r = 1; r <= REPEATS; r++)); do
    for k in "${!CONFIGS[@]}"; do
        c="${CONFIGS[$k]}"; m="${NAMES[$k]}"
        dir="$OUT/$m/run-$r"
        mkdir -p "$dir" || die "$dir: cannot create"
        rm -f "$dir/summary.json"
        sleep "$PAUSE"
        cp /proc/loadavg "$dir/loadavg" 2>/dev/null || true
        load="$(cut -d' ' -f1 "$dir/loadavg" 2>/dev/null || echo '?')"
        "$ROOT/scripts/run-mission.sh" "$c" --out "$dir" "${RUN_ARGS[@]}" >"$dir/run-mission.txt" 2>&1
        rc=$?
        [ "$rc" -ne 130 ] || exit 130
        line="$(grep -E '^RESULT: ' "$dir/run-mission.txt" | tail -n 1)"
        wall="$(grep -oE 'wall [0-9.]+ s' "$dir/run-mission.txt" | tail -n 1)"
        echo "scale-bench.sh: $m run $r/$REPEATS: ${line:-no report (exit $rc; see $dir/run-mission.txt)}${wall:+, $wall} (load $load)"
        DIRS+=("$dir")
    done
done

echo
SCALE_ARGS=(scale --out "$OUT")
[ -z "$SVG" ] || SCALE_ARGS+=(--svg "$SVG")
"$REPORT" "${SCALE_ARGS[@]}" "${DIRS[@]}"
