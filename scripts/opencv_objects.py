#!/usr/bin/env python3
"""Several targets located "by hand" with OpenCV, for the side-by-side comparison with
`surfgrasp locate --targets` (docs/measurements.md).

What a user would glue together from OpenCV's pieces: SIFT in both views and in every target
image; per view and target, each scene feature's two nearest target features (BFMatcher,
Lowe's ratio 0.8: asked from the scene's side, so that two copies of a target both keep their
matches); findHomography (RANSAC, 3 px) again and again, each time dropping the matches inside
the outline just found, while it finds at least MIN_INLIERS inliers and a convex outline;
left and right outlines of a target paired by the rows of their centres (rectified rig,
positive disparity, the smallest disparity first); the homography centres triangulated with
cv2.triangulatePoints. Prints one JSON line per scene, `{"objects": [{"target",
"camera_xyz_m"}], "timing_ms": {"total"}}`, the shape `scripts/score_objects.py` reads.

    python3 scripts/opencv_objects.py SET/manifest.json [TARGET_DIR] > opencv.jsonl
"""
import json
import sys
import time
from pathlib import Path

import cv2
import numpy as np

RATIO = 0.8
MIN_INLIERS = 12
MAX_INSTANCES = 4
MAX_ROW_PX = 6.0


def read_rig(path):
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    k1, k2 = fs.getNode("M1").mat(), fs.getNode("M2").mat()
    r, t = fs.getNode("R").mat(), fs.getNode("T").mat()
    p1 = k1 @ np.hstack([np.eye(3), np.zeros((3, 1))])
    p2 = k2 @ np.hstack([r, t.reshape(3, 1)])
    return p1, p2


def convex(corners):
    c = corners.reshape(4, 2)
    signs = []
    for i in range(4):
        a, b, d = c[i], c[(i + 1) % 4], c[(i + 2) % 4]
        signs.append(np.sign((b[0] - a[0]) * (d[1] - b[1]) - (b[1] - a[1]) * (d[0] - b[0])))
    return all(s > 0 for s in signs) or all(s < 0 for s in signs)


def instances(sift_target, scene, size):
    """The outlines found one after another in one view: (centre, corners)."""
    (tkp, tdesc), (skp, sdesc) = sift_target, scene
    if tdesc is None or sdesc is None or len(tdesc) < 2:
        return []
    knn = cv2.BFMatcher(cv2.NORM_L2).knnMatch(sdesc, tdesc, k=2)
    good = [m[0] for m in knn if len(m) == 2 and m[0].distance < RATIO * m[1].distance]
    w, h = size
    outline = np.float32([[-0.5, -0.5], [w - 0.5, -0.5], [w - 0.5, h - 0.5], [-0.5, h - 0.5]])
    centre = np.float32([[(w - 1) / 2, (h - 1) / 2]])
    found = []
    while len(good) >= MIN_INLIERS and len(found) < MAX_INSTANCES:
        src = np.float32([tkp[m.trainIdx].pt for m in good]).reshape(-1, 1, 2)
        dst = np.float32([skp[m.queryIdx].pt for m in good]).reshape(-1, 1, 2)
        hmat, mask = cv2.findHomography(src, dst, cv2.RANSAC, 3.0)
        if hmat is None or int(mask.sum()) < MIN_INLIERS:
            break
        corners = cv2.perspectiveTransform(outline.reshape(-1, 1, 2), hmat)
        if not convex(corners):
            break
        c = cv2.perspectiveTransform(centre.reshape(-1, 1, 2), hmat).reshape(2)
        found.append((c, corners.reshape(4, 2)))
        poly = corners.reshape(-1, 1, 2).astype(np.float32)
        good = [m for i, m in enumerate(good) if not mask[i]
                and cv2.pointPolygonTest(poly, skp[m.queryIdx].pt, False) < 0]
    return found


def main():
    manifest = Path(sys.argv[1])
    base = manifest.parent
    m = json.loads(manifest.read_text())
    target_dir = Path(sys.argv[2]) if len(sys.argv) > 2 else None
    names = [t["name"] for t in m["targets"]]
    if target_dir is not None:
        names = [n for n in names if (target_dir / f"{n}.png").exists()]
    sift = cv2.SIFT_create()
    targets = {}
    for t in m["targets"]:
        if t["name"] in names:
            img = cv2.imread(str(base / t["image"]), cv2.IMREAD_GRAYSCALE)
            targets[t["name"]] = (sift.detectAndCompute(img, None), (img.shape[1], img.shape[0]))
    p1, p2 = read_rig(base / m["rig"])
    for s in m["scenes"]:
        t0 = time.perf_counter()
        views = [sift.detectAndCompute(cv2.imread(str(base / s[v]), cv2.IMREAD_GRAYSCALE), None)
                 for v in ("left", "right")]
        objects = []
        for name in names:
            feats, size = targets[name]
            left, right = (instances(feats, v, size) for v in views)
            options = sorted((cl[0] - cr[0], i, j) for i, (cl, _) in enumerate(left)
                             for j, (cr, _) in enumerate(right)
                             if abs(cl[1] - cr[1]) <= MAX_ROW_PX and cl[0] > cr[0])
            used_l, used_r = set(), set()
            for _, i, j in options:
                if i in used_l or j in used_r:
                    continue
                used_l.add(i)
                used_r.add(j)
                x = cv2.triangulatePoints(p1, p2, left[i][0].reshape(2, 1).astype(np.float64),
                                          right[j][0].reshape(2, 1).astype(np.float64))
                xyz = (x[:3] / x[3]).reshape(3)
                objects.append({"target": name, "camera_xyz_m": [float(v) for v in xyz]})
        ms = (time.perf_counter() - t0) * 1e3
        print(json.dumps({"objects": objects, "timing_ms": {"total": ms}}))


if __name__ == "__main__":
    main()
