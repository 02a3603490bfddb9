#!/usr/bin/env bash
# Every test of the project: the Rust workspace's (`cargo test --workspace`), then the Python
# package's and the ROS 2 node's: a fresh virtual environment (target/py-venv) with maturin,
# pytest, NumPy, OpenCV's wheel and Cyclone DDS's Python binding from the package index, the
# wheel built and installed into it, and pytest on crates/surfgrasp-py/tests and
# crates/surfgrasp-ros2/tests (the node against Cyclone DDS, on this machine's own DDS
# domains). Ends with one line of totals over all of them.
#
#   scripts/test.sh            everything
#   SURFGRASP_SKIP_PYTHON=1 scripts/test.sh    the Rust tests only
set -euo pipefail
cd "$(dirname "$0")/.."
log=$(mktemp)
trap 'rm -f "$log"' EXIT
status=0
cargo test --workspace 2>&1 | tee "$log" || status=1
if [ "${SURFGRASP_SKIP_PYTHON:-0}" != 1 ]; then
  py_start=$SECONDS
  venv=target/py-venv
  rm -rf "$venv"
  python3 -m venv "$venv"
  "$venv/bin/pip" install -q --disable-pip-version-check maturin pytest numpy opencv-python-headless cyclonedds
  rm -rf target/wheels
  "$venv/bin/maturin" build --release -q -m crates/surfgrasp-py/Cargo.toml -o target/wheels
  "$venv/bin/pip" install -q --disable-pip-version-check target/wheels/surfgrasp-*.whl
  # The binaries the tests run: the ones `cargo test` just built (test profile, optimised).
  export SURFGRASP_BIN="$PWD/target/debug/surfgrasp"
  export SURFGRASP_ROS2_BIN="$PWD/target/debug/surfgrasp-ros2"
  "$venv/bin/pytest" -q -p no:cacheprovider crates/surfgrasp-py/tests 2>&1 | tee -a "$log" || status=1
  # The node's DDS traffic stays in a network namespace of this run's own, with only a
  # loopback interface (discovery works there without multicast); without the rights to
  # make one, the tests run on this host's interfaces, on a random DDS domain.
  ns="surfgrasp-test-$$"
  netns=()
  if ip netns add "$ns" 2>/dev/null; then
    trap 'rm -f "$log"; ip netns del "$ns" 2>/dev/null || true' EXIT
    ip netns exec "$ns" ip link set lo up
    netns=(ip netns exec "$ns")
  else
    echo "note: cannot create a network namespace; the ROS 2 tests use the host's network"
  fi
  "${netns[@]}" "$venv/bin/pytest" -q -p no:cacheprovider crates/surfgrasp-ros2/tests 2>&1 \
    | tee -a "$log" || status=1
  echo "python package and ROS 2 node: venv, wheel and tests in $((SECONDS - py_start)) s"
fi
# One closing line over every test binary and pytest (cargo prints one line per binary).
awk '/^test result:/ || /^[0-9]+ (passed|failed).* in [0-9.]+s/ {
       for (i = 1; i <= NF; i++) { if ($(i+1) ~ /^passed/) p += $i; if ($(i+1) ~ /^failed/) f += $i } }
     END { printf "%d passed, %d failed\n", p, f }' "$log"
exit $status
