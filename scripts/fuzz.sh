#!/usr/bin/env bash
# Runs the fuzz targets of fuzz/ (cargo-fuzz, libFuzzer, nightly Rust).
#
#   scripts/fuzz.sh [TARGET] [SECONDS]     one target, or every target when TARGET is omitted
#                                          or "all"; SECONDS per target (default 900)
#   JOBS=2 scripts/fuzz.sh all 900         two targets at a time (one core each)
#
# Each target starts from its committed seeds (fuzz/seeds/TARGET) and grows its corpus in
# fuzz/corpus/TARGET (not committed). A crash, hang (an input taking over 10 s) or
# out-of-memory (over 2 GB) is saved in fuzz/artifacts/TARGET; make it a regression test in
# fixtures/hostile/fuzz (see docs/reliability.md). One summary line per target: executions,
# corpus size, findings. Logs in fuzz/logs.
set -euo pipefail
cd "$(dirname "$0")/../fuzz"

target=${1:-all}
seconds=${2:-900}
jobs=${JOBS:-1}
all=$(cargo +nightly fuzz list)
if [ "$target" = all ]; then targets=$all; else
  grep -qx "$target" <<<"$all" || { echo "no fuzz target $target (have: $(echo $all))" >&2; exit 2; }
  targets=$target
fi

cargo +nightly fuzz build $([ "$target" = all ] || echo "$target") >/dev/null
mkdir -p logs

run_one() {
  local t=$1
  mkdir -p "corpus/$t" "artifacts/$t"
  local status=0
  cargo +nightly fuzz run "$t" "corpus/$t" "seeds/$t" -- \
    -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
    >"logs/$t.log" 2>&1 || status=$?
  local execs findings
  execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "logs/$t.log" | grep -o '[0-9]*$' || echo "?")
  findings=$(find "artifacts/$t" -type f | wc -l)
  printf '%-16s %5ss  %12s executions  %6s corpus  %s finding(s)  exit %s\n' \
    "$t" "$seconds" "$execs" "$(find "corpus/$t" -type f | wc -l)" "$findings" "$status"
}

pids=()
for t in $targets; do
  run_one "$t" &
  pids+=($!)
  if [ "${#pids[@]}" -ge "$jobs" ]; then wait "${pids[0]}" || true; pids=("${pids[@]:1}"); fi
done
for p in "${pids[@]}"; do wait "$p" || true; done
found=$(find artifacts -type f 2>/dev/null | wc -l)
[ "$found" -eq 0 ] || { echo "findings:"; find artifacts -type f; exit 1; }
