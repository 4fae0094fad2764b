#!/usr/bin/env bash
# separation-sweep.sh: many seeded generated missions, each judged by the
# report's independent separation check (issue 27, docs/deconfliction.md).
set -uo pipefail

usage() {
    cat <<'EOF'
Usage: scripts/separation-sweep.sh [--out DIR] [--count N] [--first-seed S]
                                   [--timeout S] [--no-build]

Draws N missions with `cbba-scenario gen` (seeds S, S+1, ...; nobody tuned on
them), cycling through sizes (6x18, 8x24, 12x36 on 9 blocks, 16x48 on 16
blocks, 20x60 on 36 blocks), topologies (full, ring, range) and faults (none,
`loss=0.2,delay=50ms`, `dup=0.1,jitter=30ms`), runs each through
scripts/run-mission.sh (deconfliction on: the default) and writes

  DIR/sweep.csv   seed, agents, tasks, topology, netem, result (OK/FAILED),
                  separated, min clearance (m), closest pair, tasks done,
                  agreement time (s), wall time (s), first problem
  DIR/<seed>/     the run (summary.json, logs, run.txt)

and prints the count of runs that were not separated. A violation found
here is a regression test to write (coordinator-free-tests/fixtures).

  --out DIR        [default: out/separation-sweep]
  --count N        missions [default: 100]
  --first-seed S   [default: 2700]
  --timeout S      per-agent timeout [default: 120]
  --no-build       use the release binaries as they are

Exit status: 0 when every run was separated; 1 otherwise; 2 for bad arguments.
EOF
}

die() { echo "separation-sweep.sh: $*" >&2; exit 2; }

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
OUT="$ROOT/out/separation-sweep"
COUNT=100
FIRST=2700
TIMEOUT=120
BUILD=1
while [ $# -gt 0 ]; do
    case "$1" in
        -h|--help) usage; exit 0 ;;
        --out) [ $# -ge 2 ] || die "--out needs a folder"; OUT="$2"; shift 2 ;;
        --count) [ $# -ge 2 ] || die "--count needs a number"; COUNT="$2"; shift 2 ;;
        --first-seed) [ $# -ge 2 ] || die "--first-seed needs a number"; FIRST="$2"; shift 2 ;;
        --timeout) [ $# -ge 2 ] || die "--timeout needs seconds"; TIMEOUT="$2"; shift 2 ;;
        --no-build) BUILD=0; shift ;;
        *) die "unknown argument '$1' (see --help)" ;;
    esac
done
[[ "$COUNT" =~ ^[0-9]+$ ]] || die "--count: '$COUNT' is not a number"
[[ "$FIRST" =~ ^[0-9]+$ ]] || die "--first-seed: '$FIRST' is not a number"

if [ "$BUILD" = 1 ]; then
    # shellcheck source=lib/build.sh
    . "$ROOT/scripts/lib/build.sh"
    build_release "$ROOT" separation-sweep.sh || exit 1
fi
BIN="$ROOT/target/release"
mkdir -p "$OUT"
CSV="$OUT/sweep.csv"
echo "seed,agents,tasks,blocks,topology,netem,result,separated,min_clearance_m,closest_pair,completed,total_tasks,agreement_s,wall_s,problem" >"$CSV"

SIZES=("6 18 9" "8 24 9" "12 36 9" "16 48 16" "20 60 36")
TOPOLOGIES=("full" "ring" "range:160")
FAULTS=("" "loss=0.2,delay=50ms" "dup=0.1,jitter=30ms")
bad=0
for ((i = 0; i < COUNT; i++)); do
    seed=$((FIRST + i))
    read -r agents tasks blocks <<<"${SIZES[$((i % ${#SIZES[@]}))]}"
    topo="${TOPOLOGIES[$(((i / ${#SIZES[@]}) % ${#TOPOLOGIES[@]}))]}"
    fault="${FAULTS[$(((i / (${#SIZES[@]} * ${#TOPOLOGIES[@]})) % ${#FAULTS[@]}))]}"
    dir="$OUT/$seed"
    mkdir -p "$dir"
    if ! "$BIN/cbba-scenario" gen --agents "$agents" --tasks "$tasks" --blocks "$blocks" \
        --seed "$seed" --topology "$topo" --out "$dir/world.toml" >"$dir/gen.txt" 2>&1; then
        echo "$seed,$agents,$tasks,$blocks,$topo,$fault,GEN-FAILED,,,,,,,,$(tail -1 "$dir/gen.txt" | tr ',' ';')" >>"$CSV"
        continue
    fi
    args=(--no-build --no-pictures --quiet --timeout "$TIMEOUT" --out "$dir/run")
    [ -n "$fault" ] && args+=(--netem "$fault")
    "$ROOT/scripts/run-mission.sh" "$dir/world.toml" "${args[@]}" >"$dir/run.txt" 2>&1
    python3 - "$dir/run/summary.json" "$seed,$agents,$tasks,$blocks,$topo,$fault" >>"$CSV" <<'EOF'
import json, sys
path, head = sys.argv[1], sys.argv[2]
try:
    s = json.load(open(path))
except Exception as e:
    print(f"{head},NO-SUMMARY,,,,,,,,{str(e).replace(',', ';')}")
    sys.exit(0)
v = s.get("verification", {})
sep = s.get("separation") or {}
pair = "-".join(str(a) for a in sep.get("agents", []))
problems = s.get("problems", [])
ok = "OK" if not problems else "FAILED"
print(",".join(str(x) for x in [
    head, ok, v.get("separated"), v.get("min_separation_m"), pair,
    s.get("completed"), s.get("total_tasks"), s.get("agreement_time_s"),
    s.get("wall_time_s"), (problems[0] if problems else "").replace(",", ";"),
]))
EOF
    line=$(tail -1 "$CSV")
    case "$line" in
        *,True,*|*,true,*) ;;
        *) bad=$((bad + 1)) ;;
    esac
    echo "[$((i + 1))/$COUNT] $line"
done
echo "separation-sweep.sh: $COUNT missions, $bad not separated (or no summary); $CSV"
[ "$bad" = 0 ]
