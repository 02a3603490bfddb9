#!/usr/bin/env python3
"""A stream with pairs dropped at random, located with and without time stamps.

Reads a `surfgrasp synth --sequence` video, keeps pairs 1 to K frames apart (gaps drawn from a
random generator seeded with K), and hands them to the Python package's `Stream` twice: with
the stamp `frame / FPS` seconds, and without (each call one frame on). Prints, per K, the frames
with the target found, how many of them were tracked, the median 3D error against the
rendering's truth, and the median frame time.

    python3 scripts/stream_gaps.py VIDEO_DIR K [K ...] [--fps 30]

Needs the package (`pip install` the wheel of crates/surfgrasp-py), NumPy and OpenCV's wheel.
"""
import argparse
import json
import random
import statistics
from pathlib import Path

import cv2
import numpy as np

import surfgrasp


def kept_frames(count, most_apart, seed):
    """Frame numbers from 0, each 1 to `most_apart` after the one before."""
    rng, keep = random.Random(seed), [0]
    while keep[-1] + 1 < count:
        step = rng.randint(1, most_apart)
        if keep[-1] + step >= count:
            break
        keep.append(keep[-1] + step)
    return keep


def run(locator, scenes, images, keep, fps, stamped):
    """Located frames of one stream: (found, tracked, median error mm, median total ms)."""
    stream = locator.stream()
    found = tracked = 0
    errors, times = [], []
    for i in keep:
        result = stream.locate(*images[i], stamp=(i / fps if stamped else None))
        scene = scenes[i]
        if scene["present"] and result.found:
            found += 1
            tracked += result.tracked
            errors.append(1000 * np.linalg.norm(result.camera_xyz_m - scene["camera_xyz_m"]))
            times.append(result.to_dict()["timing_ms"]["total"])
    return found, tracked, statistics.median(errors), statistics.median(times)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("video", type=Path)
    ap.add_argument("gaps", type=int, nargs="+")
    ap.add_argument("--fps", type=float, default=30.0)
    a = ap.parse_args()
    manifest = json.loads((a.video / "manifest.json").read_text())
    target = cv2.imread(str(a.video / "target.png"), cv2.IMREAD_GRAYSCALE)
    model = surfgrasp.Model.build(target, size_m=tuple(manifest["target_size_m"]))
    locator = surfgrasp.Locator(model, surfgrasp.Rig.load(a.video / "rig.yml"),
                                robot=a.video / "robot.yaml")
    scenes = manifest["scenes"]
    read = lambda name: cv2.imread(str(a.video / name), cv2.IMREAD_GRAYSCALE)
    images = [(read(s["left"]), read(s["right"])) for s in scenes]
    for k in a.gaps:
        keep = kept_frames(len(scenes), k, k)
        present = sum(scenes[i]["present"] for i in keep)
        line = []
        for stamped in (False, True):
            found, tracked, err, ms = run(locator, scenes, images, keep, a.fps, stamped)
            line.append("%s: found %d/%d, tracked %d, error %.3f mm, %.1f ms"
                        % ("stamps" if stamped else "counted", found, present, tracked, err, ms))
        print("gaps 1-%d (%d pairs): %s" % (k, len(keep), " | ".join(line)))


if __name__ == "__main__":
    main()
