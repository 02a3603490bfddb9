#!/usr/bin/env python3
"""Detect + describe through the Python package beside OpenCV's SURF, in one process, and
beside the Rust `surfgrasp bench` on the same images: medians over interleaved runs.

Needs a Python with OpenCV's non-free build (../shared/peers/build_opencv_nonfree.sh) and the
surfgrasp wheel installed into it, and the peers' images (make_images.py):

    $PEER_PY scripts/bench_python.py --images $PEER_IMAGES/coffee_640x480.png \\
        $PEER_IMAGES/coffee_1280x720.png [--threads 1 2] [--runs 15] [--hessian 400]

For each image and thread count it prints one JSON line: OpenCV's and surfgrasp's medians
(SURF_create(hessian).detectAndCompute, and the native surfgrasp.detect), the Rust bench's
median on the same image and threshold, and the ratios.
"""

import argparse
import json
import pathlib
import statistics
import subprocess
import time

import cv2
import numpy as np
from PIL import Image

import surfgrasp

ROOT = pathlib.Path(__file__).resolve().parents[1]


def median_ms(fn, runs):
    for _ in range(2):
        fn()
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(times)


def rust_bench(binary, image, threshold, layers, threads, runs):
    out = subprocess.run([str(binary), "--threads", str(threads), "bench", "--image", str(image),
                          "--runs", str(runs), "--threshold", str(threshold), "--layers",
                          str(layers), "--convention", "opencv"],
                         capture_output=True, text=True, check=True).stdout
    r = json.loads(out)["results"][0]
    return r["median_ms"], r["keypoints"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--images", nargs="+", required=True)
    ap.add_argument("--threads", nargs="+", type=int, default=[1, 2])
    ap.add_argument("--runs", type=int, default=15)
    ap.add_argument("--hessian", type=float, default=400)
    ap.add_argument("--rounds", type=int, default=3, help="interleaved rounds; medians of each")
    ap.add_argument("--bin", default=str(ROOT / "target" / "release" / "surfgrasp"))
    a = ap.parse_args()
    for path in a.images:
        # The non-free build has no image codecs: PIL decodes, OpenCV converts to grey.
        im = Image.open(path)
        img = (cv2.cvtColor(np.asarray(im), cv2.COLOR_RGB2GRAY) if im.mode == "RGB"
               else np.asarray(im.convert("L")))
        for n in a.threads:
            cv2.setNumThreads(n)
            theirs = cv2.xfeatures2d.SURF_create(a.hessian, 4, 3, False, False)
            ours = surfgrasp.SURF(a.hessian, 4, 3, False, False, threads=n)
            layers, ours_t = surfgrasp.detector_settings(3, a.hessian)
            rows = []
            for _ in range(a.rounds):
                cv_ms = median_ms(lambda: theirs.detectAndCompute(img, None), a.runs)
                py_ms = median_ms(lambda: ours.detectAndCompute(img, None), a.runs)
                nat_ms = median_ms(lambda: surfgrasp._native.detect(
                    img, ours_t, 4, layers, False, False, None, None, n, True, "opencv"), a.runs)
                rust_ms, rust_kp = rust_bench(a.bin, path, ours_t, layers, n, a.runs)
                rows.append((cv_ms, py_ms, nat_ms, rust_ms))
            cv_ms, py_ms, nat_ms, rust_ms = (statistics.median(c) for c in zip(*rows))
            print(json.dumps({
                "image": pathlib.Path(path).name, "threads": n, "hessianThreshold": a.hessian,
                "keypoints": {"opencv": len(theirs.detect(img)), "surfgrasp": len(ours.detect(img)),
                              "rust_bench": rust_kp},
                "median_ms": {"opencv": round(cv_ms, 2), "surf_create": round(py_ms, 2),
                              "detect": round(nat_ms, 2), "rust_bench": round(rust_ms, 2)},
                "ratio_surf_create_to_opencv": round(py_ms / cv_ms, 3),
                "ratio_per_round": [round(p / c, 3) for c, p, _, _ in rows],
                "python_overhead_surf_create": round(py_ms / rust_ms - 1, 3),
                "python_overhead_detect": round(nat_ms / rust_ms - 1, 3),
            }), flush=True)


if __name__ == "__main__":
    main()
