#!/usr/bin/env bash
# Wall time from launching every agent of a scenario to the last one exiting,
# over several runs; checks that all agree on one conflict-free assignment.
#
#   scripts/converge-bench.sh [CONFIG] [RUNS] [-- extra cbba-agent args, e.g. --netem loss=0.3]
#
# Default CONFIG configs/paper-exp2.toml, RUNS 5. Prints each run and the median.
# Over mTLS with fresh mission keys (cbba-agent keys) unless the extra args
# say --insecure (plain TCP).
# Needs the release build of the test suite: cargo test --workspace --release --no-run.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
config="${1:-$root/configs/paper-exp2.toml}"
runs="${2:-5}"
shift $(( $# > 2 ? 2 : $# )) || true
[[ "${1:-}" == "--" ]] && shift
extra=("$@")
# shellcheck source=lib/build.sh
. "$root/scripts/lib/build.sh"
bin="$(release_dir "$root")/cbba-agent"
[[ -x "$bin" ]] || { echo "build first: cargo test --workspace --release --no-run" >&2; exit 2; }
n=$(python3 -c "import tomllib,sys;print(len(tomllib.load(open(sys.argv[1],'rb'))['agents']))" "$config")
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
security=(--keys "$work/keys")
for a in "${extra[@]+"${extra[@]}"}"; do [[ "$a" == "--insecure" ]] && security=(); done
[[ ${#security[@]} -eq 0 ]] || "$bin" keys --config "$config" --out "$work/keys" >/dev/null
times=()
for r in $(seq 1 "$runs"); do
  out="$work/run-$r"
  t0=$(date +%s.%N)
  pids=()
  for ((i = 0; i < n; i++)); do
    "$bin" --config "$config" --id "$i" --out "$out" --timeout 60 "${security[@]+"${security[@]}"}" \
      "${extra[@]+"${extra[@]}"}" 2>>"$work/stderr" &
    pids+=($!)
  done
  rc=0
  for p in "${pids[@]}"; do wait "$p" || rc=$?; done
  t1=$(date +%s.%N)
  wall=$(python3 -c "print(f'{$t1 - $t0:.3f}')")
  check=$(python3 - "$out" "$n" <<'PY'
import json, sys
out, n = sys.argv[1], int(sys.argv[2])
rs = [json.load(open(f"{out}/agent-{i}.json")) for i in range(n)]
agreed = len({r["digest"] for r in rs}) == 1
winners = {}
ok = agreed
for r in rs:
    for t in r["path"]:
        ok &= t not in winners
        winners[t] = r["id"]
for t in rs[0]["tasks"]:
    if t["winner"] is not None:
        ok &= winners.get(t["task"]) == t["winner"]
conv = max(r["converged_after_s"] for r in rs)
drop = sum(r["counters"]["netem_dropped"] for r in rs)
st = ",".join(sorted({r["status"] for r in rs}))
tr = ",".join(sorted({str(r.get("transport")) for r in rs}))
print(f"transport={tr} status={st} agreed={agreed} conflict_free={ok} tasks={len(winners)} converged_after_s={conv:.3f} netem_dropped={drop}")
PY
)
  echo "run $r: wall ${wall}s exit=$rc $check"
  times+=("$wall")
done
python3 -c "import statistics,sys;v=sorted(map(float,sys.argv[1:]));print(f'median wall {statistics.median(v):.3f}s  min {v[0]:.3f}s  max {v[-1]:.3f}s  (n={len(v)})')" "${times[@]}"
