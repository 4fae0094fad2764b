#!/usr/bin/env bash
# run-mission.sh: launch one cbba-agent process per agent of a scenario, show
# their progress, inject faults, then merge, verify, print and draw the run.
set -uo pipefail

usage() {
    cat <<'EOF'
Usage: scripts/run-mission.sh [CONFIG] [--out DIR] [--netem SPEC] [--kill ID@SECONDS]...
                              [--timeout S] [--threads N] [--insecure] [--no-build]
                              [--no-pictures] [--quiet] [--agents-args ARG...]

Runs a mission: one `cbba-agent` OS process per agent of CONFIG, talking over
zenoh on 127.0.0.1, no coordinator. Then `cbba-report mission` merges their
results into DIR/summary.json, re-verifies every trajectory, prints a table
and writes SVG pictures into DIR.

  CONFIG             scenario file [default: configs/paper-exp2.toml]
  --out DIR          output folder [default: out/<mission>/]; agent-<id>.json,
                     agent-<id>.log (tracing), agent-<id>.stderr, summary.json,
                     top-view.svg, side-view-xz.svg, side-view-yz.svg,
                     space-time-x.svg, space-time-y.svg. Old results there are
                     removed first; a lock refuses two runs in one folder.
  --netem SPEC       network faults for every agent (cbba-agent --netem), e.g.
                     delay=100ms,jitter=50ms,loss=0.3,dup=0.05
  --kill ID@SECONDS  SIGKILL agent ID that many seconds after launch if it is
                     still running (repeatable): a crash-fault experiment. Its
                     tasks must go to the survivors for the run to count.
  --timeout S        agents give up after S seconds without agreement
                     [default: 300; ST-GCS planning can take minutes];
                     the runner stops everything S+30 s in.
  --threads N        leg-solving threads per bundle build, for every agent
                     (cbba-agent --threads; 1..=256). Default: each agent
                     takes the host's cores shared among the scenario's
                     agents, at least 1 (one each on a 2-core host running
                     2 or more agents). Bundles and bids do not depend on it.
  --insecure         plain TCP without authentication (the report says
                     INSECURE); by default the runner writes fresh mission
                     keys into DIR/keys (`cbba-agent keys`) and the agents
                     talk mTLS with zenoh access control (docs/security.md)
  --no-build         use the binaries in the target dir as they are (otherwise
                     `cargo test --workspace --release --no-run` first: the
                     very build `cargo test --workspace --release` makes, so
                     after the test suite nothing is compiled here)
  --no-pictures      skip the SVGs
  --quiet            no progress lines
  --agents-args ...  everything after this goes to every cbba-agent verbatim
                     (e.g. --split-after 12 --linger 3; not --timeout,
                     --listen, --connect, --out, --netem, --threads: the
                     runner sets them)

Ports: the runner asks `cbba-report free-ports N` for N distinct free ports
(below the ephemeral range, probed together, then released) and gives agent i
`--listen tls/127.0.0.1:P_i` and `--connect tls/127.0.0.1:P_j` for every
other j (tcp/ with --insecure), so two runs at once do not collide (the scenario's base_port is not
used). A port taken by another process in the instant between is reported by
that agent as a zenoh error.

Progress: every half second one line per change: each agent is `running`,
then the status in its result file (`done`, `split`, `timeout`,
`interrupted`; with `(exit N)` when the exit code is not 0), `exit N` (no
result file), or `KILLED`. Logs are never read: what the report says comes
from the agents' result files.

Exit status: 0 iff every agent not killed finished (status done), all
survivors agree, the assignment is conflict-free and complete (a killed
agent's tasks re-assigned), and the verifier passes; 1 otherwise, with the
reason on one line; 2 for bad arguments or config; 130 if interrupted.

Environment: CARGO_TARGET_DIR (where the release binaries are), CARGO.
EOF
}

die() { echo "run-mission.sh: $*" >&2; exit 2; }

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
CONFIG=""
OUT=""
NETEM=""
TIMEOUT=300
THREADS=""
BUILD=1
PICTURES=1
QUIET=0
KILLS=()
AGENT_ARGS=()
INSECURE=0

while [ $# -gt 0 ]; do
    case "$1" in
        -h|--help) usage; exit 0 ;;
        --out) [ $# -ge 2 ] || die "--out needs a folder"; OUT="$2"; shift 2 ;;
        --out=*) OUT="${1#--out=}"; shift ;;
        --netem) [ $# -ge 2 ] || die "--netem needs a spec"; NETEM="$2"; shift 2 ;;
        --netem=*) NETEM="${1#--netem=}"; shift ;;
        --kill) [ $# -ge 2 ] || die "--kill needs ID@SECONDS"; KILLS+=("$2"); shift 2 ;;
        --kill=*) KILLS+=("${1#--kill=}"); shift ;;
        --timeout) [ $# -ge 2 ] || die "--timeout needs seconds"; TIMEOUT="$2"; shift 2 ;;
        --timeout=*) TIMEOUT="${1#--timeout=}"; shift ;;
        --threads) [ $# -ge 2 ] || die "--threads needs a number"; THREADS="$2"; shift 2 ;;
        --threads=*) THREADS="${1#--threads=}"; shift ;;
        --insecure) INSECURE=1; shift ;;
        --no-build) BUILD=0; shift ;;
        --no-pictures) PICTURES=0; shift ;;
        --quiet) QUIET=1; shift ;;
        --agents-args) shift; AGENT_ARGS=("$@"); break ;;
        -*) die "unknown option $1 (see --help)" ;;
        *) [ -z "$CONFIG" ] || die "one CONFIG only (got $CONFIG and $1)"; CONFIG="$1"; shift ;;
    esac
done
if [ -z "$CONFIG" ]; then
    # Relative when run from the repository (shorter in tables and files).
    if [ "$PWD" = "$ROOT" ]; then CONFIG="configs/paper-exp2.toml"; else CONFIG="$ROOT/configs/paper-exp2.toml"; fi
fi
[ -f "$CONFIG" ] || die "$CONFIG: no such scenario file"
[[ "$TIMEOUT" =~ ^[0-9]+([.][0-9]+)?$ ]] && awk -v t="$TIMEOUT" 'BEGIN{exit !(t>0)}' \
    || die "--timeout $TIMEOUT: not a positive number of seconds"

[ -z "$THREADS" ] || { [[ "$THREADS" =~ ^[0-9]+$ ]] && [ "$THREADS" -ge 1 ] && [ "$THREADS" -le 256 ]; } \
    || die "--threads $THREADS: not a thread count in 1..=256"

for k in "${KILLS[@]+"${KILLS[@]}"}"; do
    [[ "$k" =~ ^[0-9]+@[0-9]+([.][0-9]+)?$ ]] || die "--kill $k: expected ID@SECONDS, e.g. 1@3.5"
done

# shellcheck source=lib/build.sh
. "$ROOT/scripts/lib/build.sh"
release_bins "$ROOT" "$BUILD" run-mission cbba-agent cbba-report || exit $?
AGENT="$BIN/cbba-agent"
REPORT="$BIN/cbba-report"

# Validate the scenario once, here (one clear line and exit 2 if bad).
INFO="$("$REPORT" info --config "$CONFIG" ${NETEM:+--netem "$NETEM"})" || exit 2
MISSION="$(sed -n 's/^mission=//p' <<<"$INFO")"
N="$(sed -n 's/^agents=//p' <<<"$INFO")"
[ -n "$OUT" ] || OUT="out/$MISSION"
mkdir -p "$OUT" || die "$OUT: cannot create the output folder"

# Kill schedule: KILL_AT[id] = seconds.
declare -A KILL_AT=()
for k in "${KILLS[@]+"${KILLS[@]}"}"; do
    [[ "$k" =~ ^([0-9]+)@([0-9]+([.][0-9]+)?)$ ]] || die "--kill $k: expected ID@SECONDS, e.g. 1@3.5"
    id="${BASH_REMATCH[1]}"; at="${BASH_REMATCH[2]}"
    [ "$id" -lt "$N" ] || die "--kill $k: the scenario has $N agents (ids 0..$((N - 1)))"
    KILL_AT[$id]="$at"
done

# One run per folder at a time.
exec 9>"$OUT/.run.lock"
if command -v flock >/dev/null 2>&1; then
    flock -n 9 || die "$OUT: another run is using this folder (pick another --out)"
fi
rm -f "$OUT"/agent-*.json "$OUT"/.agent-*.json.tmp "$OUT"/agent-*.log "$OUT"/agent-*.stderr \
      "$OUT"/agent-*.stdout "$OUT"/summary.json "$OUT"/*.svg "$OUT"/.killed-* "$OUT"/.pid-*

# Transport: fresh mission keys (mTLS + access control) unless --insecure.
if [ "$INSECURE" = 1 ]; then
    SCHEME=tcp
    SECURITY=(--insecure)
else
    SCHEME=tls
    "$AGENT" keys --config "$CONFIG" --out "$OUT/keys" >/dev/null || exit 2
    SECURITY=(--keys "$OUT/keys")
fi

mapfile -t PORTS < <("$REPORT" free-ports "$N") || true
[ "${#PORTS[@]}" -eq "$N" ] || die "could not find $N free ports on 127.0.0.1"

PIDS=()
APIDS=()
STATE=()
CODE=()
KILLED=()
KILLERS=()
cleanup() {
    for p in "${KILLERS[@]+"${KILLERS[@]}"}"; do kill "$p" 2>/dev/null; done
    for p in "${APIDS[@]+"${APIDS[@]}"}"; do kill -TERM "$p" 2>/dev/null; done
    sleep 1
    for p in "${APIDS[@]+"${APIDS[@]}"}"; do kill -KILL "$p" 2>/dev/null; done
}
trap 'echo; echo "run-mission.sh: interrupted, stopping the agents" >&2; cleanup; exit 130' INT TERM

now() { date +%s.%N; }
START="$(now)"
elapsed() { awk -v a="$START" -v b="$(now)" 'BEGIN{printf "%.1f", b - a}'; }

NETEM_ARGS=()
[ -z "$NETEM" ] || NETEM_ARGS=(--netem "$NETEM")
THREAD_ARGS=()
[ -z "$THREADS" ] || THREAD_ARGS=(--threads "$THREADS")
for ((i = 0; i < N; i++)); do
    CONNECT=()
    for ((j = 0; j < N; j++)); do
        [ "$j" -eq "$i" ] || CONNECT+=(--connect "$SCHEME/127.0.0.1:${PORTS[$j]}")
    done
    # A wrapper per agent waits for it and exits with its code; bash's
    # "Killed" job notice for a SIGKILLed agent goes to the wrapper's
    # silenced stderr instead of the terminal.
    (
        "$AGENT" --config "$CONFIG" --id "$i" --out "$OUT" \
            --listen "$SCHEME/127.0.0.1:${PORTS[$i]}" "${CONNECT[@]+"${CONNECT[@]}"}" \
            "${SECURITY[@]}" \
            "${NETEM_ARGS[@]+"${NETEM_ARGS[@]}"}" --timeout "$TIMEOUT" \
            "${THREAD_ARGS[@]+"${THREAD_ARGS[@]}"}" \
            "${AGENT_ARGS[@]+"${AGENT_ARGS[@]}"}" \
            >"$OUT/agent-$i.stdout" 2>"$OUT/agent-$i.stderr" &
        echo "$!" >"$OUT/.pid-$i"
        wait "$!"
        exit $?
    ) 2>/dev/null &
    PIDS[$i]=$!
    STATE[$i]=running
    CODE[$i]=""
done
# The agents' own pids (for signals).
for ((i = 0; i < N; i++)); do
    for _ in $(seq 100); do [ -s "$OUT/.pid-$i" ] && break; sleep 0.01; done
    APIDS[$i]="$(cat "$OUT/.pid-$i" 2>/dev/null)"
done
[ "$QUIET" = 1 ] || echo "run-mission.sh: $MISSION: $N agents on $SCHEME ports ${PORTS[*]}, out $OUT${NETEM:+, netem $NETEM}"
[ "$INSECURE" = 0 ] || echo "run-mission.sh: INSECURE: plain TCP, no authentication (--insecure)" >&2

# Faults: one timer per --kill, so the SIGKILL lands on time (not on the
# progress tick). It kills only an agent still running without a result and
# leaves a marker the loop below picks up.
for id in "${!KILL_AT[@]}"; do
    (
        trap 'kill "$sp" 2>/dev/null; exit 0' TERM
        sleep "$(awk -v k="${KILL_AT[$id]}" -v e="$(elapsed)" 'BEGIN{d = k - e; print (d > 0 ? d : 0)}')" & sp=$!
        wait "$sp"
        if [ ! -f "$OUT/agent-$id.json" ] && kill -0 "${APIDS[$id]}" 2>/dev/null; then
            kill -KILL "${APIDS[$id]}" 2>/dev/null && echo "$(elapsed)" >"$OUT/.killed-$id"
        else
            echo "finished" >"$OUT/.killed-$id"
        fi
    ) &
    KILLERS+=($!)
done

agent_label() { # id -> progress word (from the process and its result file)
    local i=$1 res="$OUT/agent-$1.json" st
    case "${STATE[$i]}" in
        killed) echo "KILLED" ;;
        exited)
            st=""
            [ -f "$res" ] && st="$(sed -n 's/^  "status": "\([a-z_]*\)",$/\1/p' "$res")"
            if [ -z "$st" ]; then echo "exit ${CODE[$i]}"
            elif [ "${CODE[$i]}" = 0 ]; then echo "$st"
            else echo "$st (exit ${CODE[$i]})"; fi ;;
        *) echo "running" ;;
    esac
}

DEADLINE="$(awk -v t="$TIMEOUT" 'BEGIN{print t + 30}')"
LAST_LINE=""
LAST_PRINT=0
while :; do
    running=0
    for ((i = 0; i < N; i++)); do
        [ "${STATE[$i]}" = running ] || continue
        if kill -0 "${PIDS[$i]}" 2>/dev/null; then
            running=$((running + 1))
        else
            wait "${PIDS[$i]}" 2>/dev/null; CODE[$i]=$?
            STATE[$i]=exited
        fi
    done
    el="$(elapsed)"
    # Faults that fired since the last tick.
    for id in "${!KILL_AT[@]}"; do
        [ -f "$OUT/.killed-$id" ] || continue
        at="$(cat "$OUT/.killed-$id")"
        if [ "$at" = finished ]; then
            [ "$QUIET" = 1 ] || echo "run-mission.sh: agent $id had finished by ${KILL_AT[$id]}s, not killed"
        else
            if [ "${STATE[$id]}" = running ]; then running=$((running - 1)); fi
            wait "${PIDS[$id]}" 2>/dev/null
            STATE[$id]=killed
            CODE[$id]=137
            KILLED+=("$id")
            [ "$QUIET" = 1 ] || echo "run-mission.sh: SIGKILL agent $id at ${at}s"
        fi
        unset "KILL_AT[$id]"
    done
    if [ "$QUIET" != 1 ]; then
        line=""
        for ((i = 0; i < N; i++)); do line+=" $i:$(agent_label "$i")"; done
        secs="${el%.*}"
        if [ "$line" != "$LAST_LINE" ] || [ $((secs - LAST_PRINT)) -ge 5 ]; then
            printf '[%6ss]%s\n' "$el" "$line"
            LAST_LINE="$line"
            LAST_PRINT="$secs"
        fi
    fi
    [ "$running" -gt 0 ] || break
    if awk -v e="$el" -v d="$DEADLINE" 'BEGIN{exit !(e >= d)}'; then
        echo "run-mission.sh: agents still running after ${el}s; stopping them" >&2
        for ((i = 0; i < N; i++)); do
            [ "${STATE[$i]}" = running ] && kill -TERM "${APIDS[$i]}" 2>/dev/null
        done
        sleep 3
        for ((i = 0; i < N; i++)); do
            if [ "${STATE[$i]}" = running ]; then
                kill -KILL "${APIDS[$i]}" 2>/dev/null
                wait "${PIDS[$i]}" 2>/dev/null; CODE[$i]=$?
                STATE[$i]=exited
            fi
        done
        break
    fi
    sleep 0.5
done
trap - INT TERM
WALL="$(elapsed)"
for p in "${KILLERS[@]+"${KILLERS[@]}"}"; do kill "$p" 2>/dev/null; wait "$p" 2>/dev/null; done

# Agents that failed before writing anything: show their last words.
for ((i = 0; i < N; i++)); do
    if [ "${STATE[$i]}" = exited ] && [ "${CODE[$i]}" != 0 ] && [ -s "$OUT/agent-$i.stderr" ]; then
        echo "agent $i (exit ${CODE[$i]}): $(tail -n 1 "$OUT/agent-$i.stderr")" >&2
    fi
done

REPORT_ARGS=(mission --config "$CONFIG" --out "$OUT" --wall-time "$WALL")
for id in "${KILLED[@]+"${KILLED[@]}"}"; do REPORT_ARGS+=(--killed "$id"); done
for ((i = 0; i < N; i++)); do
    [ -z "${CODE[$i]}" ] || [ "${STATE[$i]}" = killed ] || REPORT_ARGS+=(--exit "$i=${CODE[$i]}")
done
[ -z "$NETEM" ] || REPORT_ARGS+=(--netem "$NETEM")
[ "$PICTURES" = 1 ] || REPORT_ARGS+=(--no-pictures)
echo
"$REPORT" "${REPORT_ARGS[@]}"
rc=$?
[ "$rc" -le 2 ] || rc=1
exit "$rc"
