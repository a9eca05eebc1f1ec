#!/usr/bin/env bash
# Builds the seed corpora of every fuzz target from testdata/ (plus one small generated highD
# recording, its cache and a tiny run trained on it), into fuzz/corpus/<target>/.
# Use: fuzz/seed.sh   (from anywhere; needs python3 and builds the trajrisk binary, debug)
set -euo pipefail
cd "$(dirname "$0")/.."
C=fuzz/corpus
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
mkdir -p $C/{highd_tracks,highd_tracks_meta,highd_recording_meta,ngsim_raw,ngsim_csv,gzip,scene_json,config_toml,sample_cache,run_dir,checkpoint}
cp testdata/highd-tiny/01_tracks.csv $C/highd_tracks/tiny.csv
(zcat testdata/highd-sample/01_tracks.csv.gz || true) | head -300 > $C/highd_tracks/sample-head.csv
cp testdata/highd-tiny/01_tracksMeta.csv $C/highd_tracks_meta/tiny.csv
cp testdata/highd-tiny/01_recordingMeta.csv $C/highd_recording_meta/tiny.csv
cp testdata/highd-sample/01_recordingMeta.csv $C/highd_recording_meta/sample.csv
cp testdata/ngsim-tiny/trajectories-tiny.txt $C/ngsim_raw/tiny.txt
zcat testdata/ngsim-tiny/trajectories-tiny-export.csv.gz > $C/ngsim_csv/tiny-export.csv
cp testdata/ngsim-tiny/trajectories-tiny-export.csv.gz $C/gzip/tiny-export.csv.gz
gzip -c testdata/ngsim-tiny/trajectories-tiny.txt > $C/gzip/tiny.txt.gz
cp testdata/scenes/*.json $C/scene_json/
cp configs/*.toml $C/config_toml/
mkdir -p $C/commonroad && cp testdata/commonroad/*.xml $C/commonroad/

python3 fuzz/make_small_highd.py "$T/highd"
python3 fuzz/make_small_highd.py "$T/highd-3" 3 9
cat > "$T/tiny.toml" <<'TOML'
[data.split]
kind = "legacy"

[model]
embedding_size = 4
encoder_size = 5
decoder_size = 6
dyn_embedding_size = 3
conv1_depth = 4
conv2_depth = 3
attention_size = 4

[train]
rmse_epochs = 1
nll_epochs = 1
batch_size = 8
shard_size = 4
TOML
cargo build -q -p trajrisk-cli
BIN=target/debug/trajrisk
$BIN prepare --format highd --input "$T/highd" --out "$T/cache" --config "$T/tiny.toml" >/dev/null
$BIN prepare --format highd --input "$T/highd-3" --out "$T/cache-3" >/dev/null
$BIN train --data "$T/cache" --out "$T/run" --config "$T/tiny.toml" >/dev/null 2>&1
SEP=$'\n%%trajrisk-fuzz%%\n'
join() { local first=1; for f in "$@"; do [ $first = 1 ] || printf '%s' "$SEP"; first=0; cat "$f"; done; }
join "$T/cache-3/manifest.json" "$T/cache-3/samples.safetensors" > $C/sample_cache/small.bin
join "$T/run/config.toml" "$T/run/normalization.json" "$T/run/model.safetensors" > $C/run_dir/tiny.bin
join "$T/run/config.toml" "$T/run/normalization.json" "$T/run/model.safetensors" "$T/run/calibration.json" > $C/run_dir/tiny-calibrated.bin
join "$T/run/config.toml" "$T/run/normalization.json" "$T/run/checkpoint.safetensors" > $C/checkpoint/tiny.bin
du -sh $C/* | sed 's/^/seed /'
