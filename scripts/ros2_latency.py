#!/usr/bin/env python3
"""The ROS 2 node's latency against the library's own frame time, side by side in one run.

Renders a synth set (640x480 mono8), starts the node, and for each scene publishes the pair
(from Cyclone DDS, as a stereo driver would), waiting for its detections before the next:
latency is from the moment the right image's write returns to the detections' arrival. The
node's diagnostics give the library's frame time (`timing.total` of the same frames), and
`surfgrasp locate --pairs` over the same images gives it once more outside the node.

    python scripts/ros2_latency.py [--frames 40] [--node target/release/surfgrasp-ros2]
        [--cli target/release/surfgrasp] [--threads 2]

Needs cyclonedds, numpy and opencv-python in the interpreter (as scripts/test.sh installs)."""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "crates/surfgrasp-ros2/tests"))
import peer  # noqa: E402
import ros2_types as m  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=40)
    ap.add_argument("--node", default="target/release/surfgrasp-ros2")
    ap.add_argument("--cli", default="target/release/surfgrasp")
    ap.add_argument("--threads", type=int, default=2)
    a = ap.parse_args()
    tmp = Path(tempfile.mkdtemp())
    subprocess.run([a.cli, "synth", "--out", str(tmp), "--count", str(a.frames), "--seed", "5",
                    "--distance", "0.35,0.6", "--max-tilt", "30", "--absent-fraction", "0"],
                   check=True, stdout=subprocess.DEVNULL)
    man = json.loads((tmp / "manifest.json").read_text())
    rig = peer.rig_from_file(tmp / man["rig"])
    domain = 150 + os.getpid() % 70
    log = open(tmp / "node.log", "w")
    node = peer.start_node(a.node, ["--target", str(tmp / "target.png"), "--threads",
                                    str(a.threads), "--diagnostics-period", "0.5"], domain, log)
    try:
        p = peer.Peer(domain)
        p.wait_matched(node)
        latencies = []
        for i, s in enumerate(man["scenes"]):
            left = peer.load_gray(tmp / s["left"])
            right = peer.load_gray(tmp / s["right"])
            stamp = m.Time(sec=1_000 + i, nanosec=0)
            for _ in range(3):
                p.publish_pair(stamp, left, right, rig)
                sent = time.perf_counter()
                got = p.detections_at(stamp, timeout=10)
                if got is not None:
                    latencies.append((time.perf_counter() - sent) * 1e3)
                    break
            time.sleep(0.05)
        time.sleep(1.0)
        diag = p.latest_diagnostics()
    finally:
        node.terminate()
        node.wait()
    pairs = tmp / "pairs.txt"
    pairs.write_text("".join(f"{s['left']} {s['right']}\n" for s in man["scenes"]))
    out = subprocess.run([a.cli, "--threads", str(a.threads), "locate", "--pairs", str(pairs),
                          "--target", str(tmp / "target.png"), "--rig", str(tmp / man["rig"]),
                          "--json"], check=True, capture_output=True, text=True).stdout
    cli_ms = [json.loads(line)["timing_ms"]["total"] for line in out.splitlines()]
    # The first frame (with its warm-up) is left out of every median.
    lat = statistics.median(latencies[1:])
    node_frame = float(diag["frame_ms_median"])
    print(json.dumps({
        "frames": len(latencies),
        "latency_ms_median": round(lat, 2),
        "latency_ms_p90": round(sorted(latencies[1:])[int(0.9 * (len(latencies) - 1))], 2),
        "node_frame_ms_median": node_frame,
        "locate_pairs_frame_ms_median": round(statistics.median(cli_ms[1:]), 2),
        "latency_minus_frame_ms": round(lat - node_frame, 2),
        "frames_found": diag["frames_found"],
        "frames_dropped": diag["frames_dropped"],
    }, indent=1))


if __name__ == "__main__":
    main()
