#!/bin/bash
# Replay by file with models that never saw the file: each real-us101 scenario (the 2018a
# files) is the test file in turn (configs/real-us101.toml: every file sharing a vehicle with it
# left out of training), the simulated-traffic model BASE is fine-tuned on the remaining files
# with FT_CONFIG (as scripts/real_us101_finetune_cv.sh does), and `trajrisk replay` replays the
# test file with that fold's model. One JSON line per file on stdout ({"file", "replay"}):
#   scripts/real_us101_replay_cv.sh ../shared/data/real-us101 > replay_cv.jsonl
#   python3 scripts/replay_table.py replay_cv.jsonl
# RISK_CONFIG (optional): a run configuration whose [risk] the replays use.
# RUNS (optional): a directory that keeps each fold's model as RUNS/FILE and, on a later call,
# replays with the model found there instead of training it again (another RISK_CONFIG, the
# same folds).
# REPLAY_ARGS (optional): more arguments of `trajrisk replay`, e.g. "--candidates".
set -euo pipefail
R=${1:-../shared/data/real-us101}
BASE=${2:-models/csp-gan-lstm-highd-sim}
FT=${3:-configs/model-real-us101-finetune.toml}
B=${4:-target/release/trajrisk}
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
[ -n "${RUNS:-}" ] && mkdir -p "$RUNS"
INPUTS=$(ls "$R"/*.xml.gz | grep -v 2020a)
for f in $INPUTS; do
  n=$(basename "$f" .xml.gz)
  run="$TMP/run"
  [ -n "${RUNS:-}" ] && run="$RUNS/$n"
  if [ -z "${RUNS:-}" ] || [ ! -f "$run/model.safetensors" ]; then
    python3 scripts/real_us101_fold.py "$n" $INPUTS > "$TMP/f.toml"
    rm -rf "$TMP/cache" "$run"
    "$B" prepare --format commonroad --input $INPUTS --out "$TMP/cache" --config "$TMP/f.toml" --json > "$TMP/p.json"
    "$B" train --data "$TMP/cache" --out "$run" --config "$FT" --init "$BASE" --quiet 2> "$TMP/train.log" \
      || { cat "$TMP/train.log" >&2; exit 1; }
  fi
  if "$B" replay --format commonroad --input "$f" --run "$run" ${RISK_CONFIG:+--config "$RISK_CONFIG"} \
    ${REPLAY_ARGS:-} --json > "$TMP/r.json" 2> "$TMP/r.err"; then
    printf '{"file": "%s", "replay": %s}\n' "$n" "$(cat "$TMP/r.json")"
  else
    printf '{"file": "%s", "error": "%s"}\n' "$n" "$(tr -d '"\n' < "$TMP/r.err")"
  fi
done
