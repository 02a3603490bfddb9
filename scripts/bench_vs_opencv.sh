#!/usr/bin/env bash
# Side-by-side detect+describe timings of surfgrasp's SURF and OpenCV's, in one run.
# OURS_THRESHOLD sets surfgrasp's threshold (default 400; about 1000 gives OpenCV-400-like counts).
# Needs the peers' OpenCV build (see ../shared/peers/README.md):
#   PEER_PY=/path/to/.venv-nonfree/bin/python PEER_IMAGES=/path/to/peer-images scripts/bench_vs_opencv.sh
set -euo pipefail
cd "$(dirname "$0")/.."
PEERS=${PEERS:-../shared/peers}
PY=${PEER_PY:?set PEER_PY to the python of the peers venv with OpenCV non-free}
IMG=${PEER_IMAGES:?set PEER_IMAGES to the folder make_images.py wrote}
# 100 runs: fifteen of a few milliseconds had not settled on the 2-core machine (docs/measurements.md).
RUNS=${RUNS:-100}
cargo build --release -q
for mode in oriented upright; do
  up=""; m=opencv-surf
  [ "$mode" = upright ] && { up="--upright"; m=opencv-surf-upright; }
  for t in 1 2; do
    for f in coffee_640x480 coffee_1280x720; do
      cv=$("$PY" "$PEERS/peer_features.py" "$IMG/$f.png" --method $m --threads $t -n "$RUNS" --hessian 400 2>/dev/null \
        | python3 -c 'import json,sys; d=json.load(sys.stdin); print(d["keypoints"], d["ms_median"])')
      us=$(./target/release/surfgrasp --threads $t bench --image "$IMG/$f.png" --runs "$RUNS" --threshold "${OURS_THRESHOLD:-400}" $up \
        | python3 -c 'import json,sys; r=json.load(sys.stdin)["results"][0]; print(r["keypoints"], round(r["median_ms"],2))')
      set -- $cv $us
      echo "$f $mode threads=$t  opencv: $1 kp $2 ms   surfgrasp: $3 kp $4 ms   ratio $(python3 -c "print(round($4/$2,3))")"
    done
  done
done
