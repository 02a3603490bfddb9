#!/usr/bin/env bash
# The scaling and memory tables of docs/measurements.md: detect+describe time against image
# area (0.3, 1, 3 and 12 Mpx crops of a mosaic of real photos) and against keypoint count (one
# VGA image, several thresholds), at 1 and 2 threads; peak resident memory of `detect` on the
# 12-Mpx image and of `locate` on the built-in VGA stereo sample with a saved target model.
#   PY=/path/to/python-with-Pillow scripts/bench_scaling.sh [OUT_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-python3}
OUT=${1:-target/scaling}
RUNS=${RUNS:-7}
cargo build --release -q
BIN=./target/release/surfgrasp
"$PY" scripts/make_scaling_images.py "$OUT" >/dev/null
row() { TH=$2 python3 -c '
import json, os, sys
r = json.load(sys.stdin)["results"][0]
s, mpx = r["median_stage_ms"], r["width"] * r["height"] / 1e6
print("%dx%d %.2f Mpx threads=%d threshold=%s kp=%d median=%.1f ms detect=%.1f describe=%.1f"
      " us/kp(describe)=%.1f ms/Mpx(detect)=%.1f" % (r["width"], r["height"], mpx, r["threads"],
      os.environ["TH"], r["keypoints"], r["median_ms"], s["detect"], s["describe"],
      1000 * s["describe"] / max(r["keypoints"], 1), s["detect"] / mpx))' <<<"$1"; }
echo "# time against area (threshold 1000)"
for wh in 640x480 1152x864 2048x1536 4096x3072; do
  for t in 1 2; do
    row "$($BIN --threads $t bench --image "$OUT/mosaic_$wh.png" --threshold 1000 --runs "$RUNS")" 1000
  done
done
echo "# time against keypoint count (640x480)"
for th in 200 500 1000 2000 5000; do
  for t in 1 2; do
    row "$($BIN --threads $t bench --image "$OUT/mosaic_640x480.png" --threshold $th --runs "$RUNS")" $th
  done
done
echo "# peak resident memory"
for t in 1 2; do
  /usr/bin/time -f "detect 4096x3072 threshold 1000 threads=$t: max RSS %M kB" \
    $BIN --threads $t detect "$OUT/mosaic_4096x3072.png" --threshold 1000 --json >/dev/null
done
rm -rf "$OUT/sample" && $BIN locate --save-sample "$OUT/sample" >/dev/null
$BIN model build "$OUT/sample/target.png" -o "$OUT/sample/target.model" >/dev/null
for t in 1 2; do
  /usr/bin/time -f "locate VGA pair, saved model, threads=$t: max RSS %M kB" \
    $BIN --threads $t locate --target "$OUT/sample/target.model" --left "$OUT/sample/left.png" \
    --right "$OUT/sample/right.png" --rig "$OUT/sample/rig.yaml" --robot "$OUT/sample/robot.yaml" --json >/dev/null
done
