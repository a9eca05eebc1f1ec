#!/bin/bash
# Trains models/csp-gan-lstm-real-us101 as shipped: the simulated-traffic model
# (models/csp-gan-lstm-highd-sim) fine-tuned on ALL real-us101 2018a files (no test split; the
# held-out figures are the cross-validation of scripts/real_us101_finetune_cv.sh with the same
# recipe). Early stopping watches USA_US101-13 (as in most cross-validation folds); its
# vehicle-sharing partners stay in training.
#   scripts/real_us101_train_shipped.sh ../shared/data/real-us101 OUT_RUN [BINARY]
set -euo pipefail
R=${1:-../shared/data/real-us101}
OUT=${2:?run directory to write}
B=${3:-target/release/trajrisk}
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
INPUTS=$(ls "$R"/*.xml.gz | grep -v 2020a)
cp configs/real-us101.toml "$TMP/f.toml"
printf 'val_files = ["USA_US101-13_1_T-1"]\nisolate_val = false\n\n[data]\ntrain_stride_s = 0.2\n' >> "$TMP/f.toml"
"$B" prepare --format commonroad --input $INPUTS --out "$TMP/cache" --config "$TMP/f.toml"
"$B" train --data "$TMP/cache" --out "$OUT" --config configs/model-real-us101-finetune.toml \
  --init models/csp-gan-lstm-highd-sim --quiet
cp "$TMP/cache/manifest.json" "$OUT/data-manifest.json"
