#!/usr/bin/env bash
# Writes a fixed set of datasets with binary $1 into folder $2, for compare_datasets.py: the demo
# scene, photos with objects, flat layout with both flow formats, webdataset tars.
set -euo pipefail
B=$1; OUT=$2; P=${3:-../shared/data/photos}
mkdir -p "$OUT"
$B generate --out "$OUT/demo" --pairs-per-image 3 --overwrite -q
for p in astronaut.png flower.jpg camera.png; do
  $B generate "$P/$p" --out "$OUT/${p%.*}" --pairs-per-image 2 --objects 2 --seed 7 --overwrite -q
done
$B generate --images "$P" --out "$OUT/flat" --layout flat --format both --seed 3 --overwrite -q
$B generate --images "$P" --out "$OUT/wds" --layout webdataset --shard-size 3 --seed 3 --overwrite -q
