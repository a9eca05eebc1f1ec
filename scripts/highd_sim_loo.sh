#!/bin/bash
# Leave one recording out on the simulated highD-format recordings: for each held-out recording
# H (01, 03, 04, 05), train with each CONFIG on the other three (time-block split over them) and
# score every window of H (t0 every 1 s, split by vehicle id so that none is dropped), beside
# constant velocity on the same windows. One JSON line per (H, config) on stdout:
#   scripts/highd_sim_loo.sh ../shared/data/highd-sim configs/model-highd-sim-1s-floor.toml \
#       configs/model-highd-sim-modes.toml > loo.jsonl
#   python3 scripts/loo_table.py loo.jsonl
# Runs train on one thread each, two at a time (B: the binary, default target/release/trajrisk).
set -euo pipefail
D=${1:-../shared/data/highd-sim}
shift
CONFIGS=("$@")
B=${B:-target/release/trajrisk}
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
for H in 01 03 04 05; do
  mkdir -p "$TMP/in$H"
  for O in 01 03 04 05; do
    [ "$O" = "$H" ] || ln -s "$(realpath "$D")/${O}_"* "$TMP/in$H/"
  done
  "$B" prepare --format highd --input "$TMP/in$H" --out "$TMP/train$H" > /dev/null
  "$B" prepare --format highd --input "$(realpath "$D")/${H}_tracks.csv.gz" --out "$TMP/rec$H" \
    --config configs/legacy-split.toml > /dev/null
  cv=$("$B" baseline --data "$TMP/rec$H" --model cv --split all --json)
  for i in "${!CONFIGS[@]}"; do
    "$B" train --data "$TMP/train$H" --out "$TMP/run$H-$i" --config "${CONFIGS[$i]}" \
      --threads 1 --quiet 2> "$TMP/train$H-$i.log" &
  done
  wait
  for i in "${!CONFIGS[@]}"; do
    ev=$("$B" eval --run "$TMP/run$H-$i" --data "$TMP/rec$H" --split all --json)
    printf '{"held_out": "%s", "config": "%s", "eval": %s, "cv": %s}\n' \
      "$H" "${CONFIGS[$i]}" "$ev" "$cv"
  done
done
