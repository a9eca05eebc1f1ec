#!/usr/bin/env bash
# Fuzzes every target for SECONDS (default 600) each, two at a time, under nice -n 19, with a
# 10 s per-input timeout (wall clock; a hang) and a 2 GiB memory limit (an out-of-memory). The targets are
# built once and copied aside, so editing the tree meanwhile does not change what runs. Logs in
# fuzz/logs/<target>.log, findings in fuzz/artifacts/<target>/, the commit in fuzz/logs/COMMIT.
# Use: fuzz/seed.sh && fuzz/run-all.sh [SECONDS] [TARGET...]
set -uo pipefail
cd "$(dirname "$0")/.."
SECONDS_EACH=${1:-600}
shift || true
TARGETS=("$@")
if [ ${#TARGETS[@]} -eq 0 ]; then
    mapfile -t TARGETS < <(cargo +nightly fuzz list)
fi
mkdir -p fuzz/logs
nice -n 19 cargo +nightly fuzz build -s none -O >/dev/null 2>&1 || { echo "fuzz build failed"; exit 1; }
BIN=$(mktemp -d)
for t in "${TARGETS[@]}"; do cp "fuzz/target/x86_64-unknown-linux-gnu/release/$t" "$BIN/"; done
git rev-parse HEAD > fuzz/logs/COMMIT
git status --short -- crates fuzz/fuzz_targets >> fuzz/logs/COMMIT
run() {
    local t=$1
    mkdir -p "fuzz/corpus/$t" "fuzz/artifacts/$t"
    local start=$(date +%s)
    RAYON_NUM_THREADS=1 nice -n 19 "$BIN/$t" -artifact_prefix="fuzz/artifacts/$t/" "fuzz/corpus/$t" \
        -max_total_time="$SECONDS_EACH" -timeout=10 -report_slow_units=1 -rss_limit_mb=2048 -print_final_stats=1 \
        > "fuzz/logs/$t.log" 2>&1
    local rc=$?
    local crashes=$(ls "fuzz/artifacts/$t" | wc -l)
    echo "$t: exit $rc, $(( $(date +%s) - start )) s, $(grep -a -E '^stat::number_of_executed_units' "fuzz/logs/$t.log" | tail -1 | awk '{print $2}') executions, $crashes findings"
}
i=0
for t in "${TARGETS[@]}"; do
    run "$t" &
    i=$((i + 1))
    if [ $((i % 2)) -eq 0 ]; then wait; fi
done
wait
