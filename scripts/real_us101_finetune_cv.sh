#!/bin/bash
# Cross-validation by file of a fine-tuning recipe on real-us101 (the 2018a files): each file is
# the test split in turn (configs/real-us101.toml: causal smoothing, every file sharing a vehicle
# with the test file left out), a fresh fine-tune of BASE on the remaining files (their windows
# every 0.2 s for training, the paper's 1 s grid for validation and test; FT_CONFIG's [train]) is
# scored on the test file beside constant velocity and acceleration. Early stopping watches one
# remaining file (the first by name with windows; its partners stay in training, `isolate_val = false`). No fold's test file is in
# its fine-tuning data; BASE (simulated traffic) shares nothing with the real files.
# One line per file on stdout, in the format of scripts/real_us101_per_file.sh:
#   scripts/real_us101_finetune_cv.sh ../shared/data/real-us101 BASE FT_CONFIG [BINARY] > cv.log
#   python3 scripts/real_us101_per_file_table.py cv.log "fine-tuned"
set -euo pipefail
R=${1:-../shared/data/real-us101}
BASE=${2:-models/csp-gan-lstm-highd-sim}
FT=${3:-configs/model-real-us101-finetune.toml}
B=${4:-target/release/trajrisk}
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
INPUTS=$(ls "$R"/*.xml.gz | grep -v 2020a)
for f in $INPUTS; do
  n=$(basename "$f" .xml.gz)
  python3 scripts/real_us101_fold.py "$n" $INPUTS > "$TMP/f.toml"
  rm -rf "$TMP/cache" "$TMP/run"
  "$B" prepare --format commonroad --input $INPUTS --out "$TMP/cache" --config "$TMP/f.toml" --json > "$TMP/p.json"
  t=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['windows']['test'])" "$TMP/p.json")
  if [ "$t" = "0" ]; then echo "$n 0"; continue; fi
  "$B" train --data "$TMP/cache" --out "$TMP/run" --config "$FT" --init "$BASE" --quiet 2> "$TMP/train.log" \
    || { cat "$TMP/train.log" >&2; exit 1; }
  cv=$("$B" baseline --data "$TMP/cache" --model cv --split test --json)
  ca=$("$B" baseline --data "$TMP/cache" --model ca --split test --json)
  m=$("$B" eval --run "$TMP/run" --data "$TMP/cache" --split test --json)
  echo "$n $t CV=$cv CA=$ca MODEL=$m"
done
