#!/usr/bin/env bash
# Portability check: build surfgrasp for aarch64, run the SURF crate's tests under
# qemu's user-mode emulation (its kernels take the NEON path there), and compare `detect` and
# `locate` on aarch64 with the native x86-64 build, bit for bit where they should be.
# Needs the aarch64 standard library, a cross linker and qemu, e.g. on Debian:
#   rustup target add aarch64-unknown-linux-gnu
#   apt-get install gcc-aarch64-linux-gnu qemu-user
# Usage: scripts/check_aarch64.sh [IMAGE...]   (default: the shared data's box_in_scene and graf img1)
set -euo pipefail
cd "$(dirname "$0")/.."
DATA=${SURFGRASP_DATA:-../shared/data}
TGT=aarch64-unknown-linux-gnu
DIR=${A64_TARGET_DIR:-target/aarch64-check}
export CARGO_TARGET_AARCH64_UNKNOWN_LINUX_GNU_LINKER=${A64_LINKER:-aarch64-linux-gnu-gcc}
export CARGO_TARGET_AARCH64_UNKNOWN_LINUX_GNU_RUNNER="qemu-aarch64 -L ${A64_SYSROOT:-/usr/aarch64-linux-gnu}"
cargo build --release -q
cargo build --release -q --target $TGT --target-dir "$DIR" -p surfgrasp-cli --bin surfgrasp
cargo test --release -q --target $TGT --target-dir "$DIR" -p surfgrasp-surf 2>&1 | grep -E 'test result|FAILED|panicked'
X86=./target/release/surfgrasp
ARM="$CARGO_TARGET_AARCH64_UNKNOWN_LINUX_GNU_RUNNER $DIR/$TGT/release/surfgrasp"
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
[ $# -gt 0 ] || set -- "$DATA/opencv-box/box_in_scene.png" "$DATA/oxford/graf/img1.png"
for img in "$@"; do
  $X86 --threads 2 detect "$img" --json --descriptors "$TMP/x.npy" >"$TMP/x.json"
  $ARM --threads 2 detect "$img" --json --descriptors "$TMP/a.npy" >"$TMP/a.json"
  python3 - "$img" "$TMP" <<'PY'
import json, sys
d = sys.argv[2]
a, b = (json.load(open(f"{d}/{s}.json")) for s in "ax")
for j in (a, b):
    j.pop("timing_ms", None)
same_npy = open(f"{d}/a.npy", "rb").read() == open(f"{d}/x.npy", "rb").read()
print(f"detect {sys.argv[1]}: {len(b['keypoints'])} keypoints; JSON identical: {a == b}; descriptors identical: {same_npy}")
sys.exit(0 if a == b and same_npy else 1)
PY
done
$X86 --threads 1 locate --json >"$TMP/x.json"
$ARM --threads 1 locate --json >"$TMP/a.json"
python3 - "$TMP" <<'PY'
import json, sys
a, b = (json.load(open(f"{sys.argv[1]}/{s}.json")) for s in "ax")
worst = {}
def walk(x, y, path):
    if isinstance(x, dict):
        for k in x:
            if k != "timing_ms":
                walk(x[k], y[k], f"{path}.{k}")
    elif isinstance(x, list):
        assert len(x) == len(y), path
        for u, v in zip(x, y):
            walk(u, v, path)
    elif isinstance(x, float) and x != y:
        top = path.split(".")[1]
        worst[top] = max(worst.get(top, 0.0), abs(x - y))
    else:
        assert x == y, (path, x, y)
walk(a, b, "")
print("locate: found", a["found"], "camera_xyz_m", a["camera_xyz_m"])
print("locate: fields that differ (largest absolute difference):", worst or "none")
# SURF, matching, localisation and triangulation must agree exactly. The pose's refinement
# iterates through libm's atan2, hypot, sin and cos, which each platform's C library may round
# differently in the last bit, so its fields may differ far below a micrometre.
sys.exit(0 if all(v < 1e-6 for v in worst.values()) and "camera_xyz_m" not in worst else 1)
PY
