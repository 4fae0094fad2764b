#!/usr/bin/env bash
# tls-cost.sh: what mTLS + zenoh access control cost, measured in one run:
# the same scenario over TLS (fresh mission keys) and over plain TCP
# (--insecure), runs interleaved (tls, tcp, tls, tcp, ...) so both see the
# same machine load. Per run: wall time from launching the agents to the
# last exit, and agreement time (latest agent's agreed_after_s). Prints each
# run, then the medians per transport and the difference.
#
#   scripts/tls-cost.sh [CONFIG] [RUNS]     default configs/paper-exp2.toml, 5
#
# Needs the release binaries (cargo test --workspace --release --no-run).
# Exit 0 when every run agreed; 1 otherwise; 2 for bad arguments.
set -uo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
config="${1:-$root/configs/paper-exp2.toml}"
runs="${2:-5}"
[[ -f "$config" ]] || { echo "tls-cost.sh: $config: no such scenario file" >&2; exit 2; }
[[ "$runs" =~ ^[1-9][0-9]*$ ]] || { echo "tls-cost.sh: RUNS $runs: not a positive integer" >&2; exit 2; }
# shellcheck source=lib/build.sh
. "$root/scripts/lib/build.sh"
bin="$(release_dir "$root")/cbba-agent"
report="$(release_dir "$root")/cbba-report"
for b in "$bin" "$report"; do
  [[ -x "$b" ]] || { echo "tls-cost.sh: $b: build first (cargo test --workspace --release --no-run)" >&2; exit 2; }
done
n="$("$report" info --config "$config" | sed -n 's/^agents=//p')" || exit 2
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
"$bin" keys --config "$config" --out "$work/keys" >/dev/null || exit 2
rows="$work/rows"
: >"$rows"
fail=0
for r in $(seq 1 "$runs"); do
  for mode in tls tcp; do
    out="$work/$mode-$r"
    mapfile -t ports < <("$report" free-ports "$n")
    [[ "${#ports[@]}" -eq "$n" ]] || { echo "tls-cost.sh: no $n free ports" >&2; exit 1; }
    if [[ "$mode" == tls ]]; then sec=(--keys "$work/keys"); else sec=(--insecure); fi
    t0=$(date +%s.%N)
    pids=()
    for ((i = 0; i < n; i++)); do
      conn=()
      for ((j = 0; j < n; j++)); do
        [[ $j -eq $i ]] || conn+=(--connect "$mode/127.0.0.1:${ports[$j]}")
      done
      "$bin" --config "$config" --id "$i" --out "$out" --timeout 120 "${sec[@]}" \
        --listen "$mode/127.0.0.1:${ports[$i]}" "${conn[@]}" 2>>"$work/stderr" &
      pids+=($!)
    done
    rc=0
    for p in "${pids[@]}"; do wait "$p" || rc=$?; done
    t1=$(date +%s.%N)
    line=$(python3 - "$out" "$n" "$t0" "$t1" "$mode" "$rc" <<'PY'
import json, sys
out, n, t0, t1, mode, rc = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4]), sys.argv[5], int(sys.argv[6])
try:
    rs = [json.load(open(f"{out}/agent-{i}.json")) for i in range(n)]
except OSError as e:
    print(f"{mode} nan nan missing result: {e}")
    sys.exit()
agreed = len({r["digest"] for r in rs}) == 1 and all(r["status"] == "done" for r in rs)
ag = [r.get("agreed_after_s") for r in rs]
agree = max(ag) if all(a is not None for a in ag) else float("nan")
tr = ",".join(sorted({str(r.get("transport")) for r in rs}))
ok = "ok" if agreed and rc == 0 else f"FAILED (exit {rc}, agreed {agreed})"
print(f"{mode} {t1 - t0:.3f} {agree:.3f} transport={tr} digest={rs[0]['digest']} {ok}")
PY
)
    echo "run $r: $line"
    echo "$line" >>"$rows"
    [[ "$line" == *" ok" ]] || fail=1
  done
done
python3 - "$rows" <<'PY'
import statistics, sys
rows = [l.split() for l in open(sys.argv[1]) if l.strip()]
med = {}
for mode in ("tls", "tcp"):
    w = [float(r[1]) for r in rows if r[0] == mode]
    a = [float(r[2]) for r in rows if r[0] == mode]
    med[mode] = (statistics.median(w), statistics.median(a))
    print(f"{mode}: median wall {med[mode][0]:.3f} s, median agreement {med[mode][1]:.3f} s (n={len(w)})")
dw = med["tls"][0] - med["tcp"][0]
da = med["tls"][1] - med["tcp"][1]
print(f"tls - tcp: wall {dw:+.3f} s, agreement {da:+.3f} s")
PY
exit "$fail"
