#!/bin/bash
# Each real-us101 scenario (the 2018a files) as the test split in turn (configs/real-us101.toml,
# causal smoothing; files sharing a vehicle with the test file left out), scored by constant
# velocity, constant acceleration and a model run directory; one line per file on stdout.
#   scripts/real_us101_per_file.sh ../shared/data/real-us101 [RUN] [TRAJRISK_BINARY] > per_file.log
#   python3 scripts/real_us101_per_file_table.py per_file.log
set -euo pipefail
R=${1:-../shared/data/real-us101}
RUN=${2:-models/csp-gan-lstm-highd-sim}
B=${3:-target/release/trajrisk}
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
INPUTS=$(ls "$R"/*.xml.gz | grep -v 2020a)
for f in $INPUTS; do
  n=$(basename "$f" .xml.gz)
  cp configs/real-us101.toml "$TMP/f.toml"
  echo "test_files = [\"$n\"]" >> "$TMP/f.toml"
  "$B" prepare --format commonroad --input $INPUTS --out "$TMP/cache" --config "$TMP/f.toml" --json > "$TMP/p.json"
  t=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['windows']['test'])" "$TMP/p.json")
  if [ "$t" = "0" ]; then echo "$n 0"; continue; fi
  cv=$("$B" baseline --data "$TMP/cache" --model cv --split test --json)
  ca=$("$B" baseline --data "$TMP/cache" --model ca --split test --json)
  m=$("$B" eval --run "$RUN" --data "$TMP/cache" --split test --json)
  echo "$n $t CV=$cv CA=$ca MODEL=$m"
done
