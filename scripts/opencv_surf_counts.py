#!/usr/bin/env python3
"""Writes crates/surfgrasp-py/tests/fixtures/opencv_surf_counts.json: OpenCV SURF's keypoint
counts on natural images of the shared data at several hessianThresholds, and OpenCV's own
keypoints on one image, so that the Python package's tests hold ``SURF_create`` to OpenCV's
meaning of ``hessianThreshold`` and to its keypoint conventions without OpenCV's non-free
build.

Run once with the peers' OpenCV build (../shared/peers/build_opencv_nonfree.sh):

    PEER_PY=/path/to/.venv-nonfree/bin/python
    $PEER_PY scripts/opencv_surf_counts.py [--data ../shared/data] [--out FILE]
"""

import argparse
import json
import os
import pathlib

import cv2
import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
# Natural images of the shared data (relative paths), read as OpenCV reads them in grey.
IMAGES = [
    "opencv-box/box.png",
    "opencv-box/box_in_scene.png",
    "oxford/graf/img1.png",
    "oxford/boat/img1.png",
    "oxford/bikes/img1.png",
    "oxford/leuven/img1.png",
    "middlebury/2014-Q/Adirondack/im0.png",
    "middlebury/2014-Q/Motorcycle/im0.png",
    "middlebury/2014-Q/Playtable/im0.png",
]
THRESHOLDS = [100, 400, 1000, 2500]
# OpenCV's keypoints of this image, strongest first, for the convention checks.
KEYPOINT_IMAGE = "oxford/boat/img1.png"
KEYPOINT_THRESHOLD = 1000
KEYPOINTS_KEPT = 300


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", default=os.environ.get("SURFGRASP_DATA",
                                                     str(ROOT.parent / "shared" / "data")))
    ap.add_argument("--out", default=str(ROOT / "crates" / "surfgrasp-py" / "tests" /
                                         "fixtures" / "opencv_surf_counts.json"))
    a = ap.parse_args()
    data = pathlib.Path(a.data)
    counts = []
    for rel in IMAGES:
        img = cv2.imread(str(data / rel), cv2.IMREAD_GRAYSCALE)
        for t in THRESHOLDS:
            for upright in (False, True):
                s = cv2.xfeatures2d.SURF_create(t, 4, 3, False, upright)
                counts.append({"image": rel, "hessianThreshold": t, "upright": upright,
                               "count": len(s.detect(img))})
                print(rel, t, upright, counts[-1]["count"])
    img = cv2.imread(str(data / KEYPOINT_IMAGE), cv2.IMREAD_GRAYSCALE)
    kps = cv2.xfeatures2d.SURF_create(KEYPOINT_THRESHOLD).detect(img)
    kps = sorted(kps, key=lambda k: -k.response)[:KEYPOINTS_KEPT]
    out = {
        "opencv": cv2.__version__,
        "surf": "cv2.xfeatures2d.SURF_create(hessianThreshold, nOctaves=4, nOctaveLayers=3, extended=False, upright)",
        "counts": counts,
        "keypoints": {
            "image": KEYPOINT_IMAGE,
            "hessianThreshold": KEYPOINT_THRESHOLD,
            "fields": ["x", "y", "size", "angle", "response", "octave", "class_id"],
            "rows": [[round(k.pt[0], 3), round(k.pt[1], 3), round(k.size, 3), round(k.angle, 3),
                      round(k.response, 2), k.octave, k.class_id] for k in kps],
        },
    }
    pathlib.Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    pathlib.Path(a.out).write_text(json.dumps(out, indent=1) + "\n")
    print("wrote", a.out)


if __name__ == "__main__":
    main()
