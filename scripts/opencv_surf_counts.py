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
from PIL import Image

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


def grey(path):
    """The image in grey: a grey PNG as it is, a colour one through cv2.cvtColor (the
    non-free build has no image codecs; the tests read the same pixels with cv2.imread)."""
    im = Image.open(path)
    if im.mode == "L":
        return np.asarray(im)
    return cv2.cvtColor(np.asarray(im.convert("RGB")), cv2.COLOR_RGB2GRAY)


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
        img = grey(data / rel)
        for t in THRESHOLDS:
            for layers, upright in ((3, False), (3, True), (2, False), (4, False)):
                s = cv2.xfeatures2d.SURF_create(t, 4, layers, False, upright)
                counts.append({"image": rel, "hessianThreshold": t, "nOctaveLayers": layers,
                               "upright": upright, "count": len(s.detect(img))})
                print(rel, t, layers, upright, counts[-1]["count"])
    img = grey(data / KEYPOINT_IMAGE)
    kps = cv2.xfeatures2d.SURF_create(KEYPOINT_THRESHOLD).detect(img)
    kps = sorted(kps, key=lambda k: -k.response)[:KEYPOINTS_KEPT]
    out = {
        "opencv": cv2.__version__,
        "grey": "grey PNGs as they are, colour ones through cv2.cvtColor(..., COLOR_RGB2GRAY)",
        "surf": "cv2.xfeatures2d.SURF_create(hessianThreshold, nOctaves=4, nOctaveLayers, extended=False, upright)",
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
