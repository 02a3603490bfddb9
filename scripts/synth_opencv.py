#!/usr/bin/env python3
"""OpenCV by hand on a `surfgrasp synth` set, as an outside check of the renderer's truth and a
baseline for `surfgrasp eval`: SIFT (or SURF with the non-free build) on the target and on each
image, 2-NN ratio test 0.8, cv2.findHomography (RANSAC 3 px) with at least 12 inliers in each
view (`--min-inliers`), the target centre ((w-1)/2, (h-1)/2) mapped into both images, cv2.undistortPoints with
the manifest's rig.yml, cv2.triangulatePoints, compared with the manifest's camera_xyz_m.

    python scripts/synth_opencv.py DIR/manifest.json [--method sift|surf] [--out result.json]

Prints detection rate, false positives and the Euclidean error (mm) overall and on the subsets
`surfgrasp eval` reports (tilt <= 50 degrees, distance <= 0.6 m).
"""
import argparse
import json
import os

import cv2
import numpy as np

ap = argparse.ArgumentParser()
ap.add_argument("manifest")
ap.add_argument("--method", default="sift", choices=["sift", "surf"])
ap.add_argument("--out")
ap.add_argument("--min-inliers", type=int, default=12, help="fewest RANSAC inliers per view")
a = ap.parse_args()
base = os.path.dirname(os.path.abspath(a.manifest))
m = json.load(open(a.manifest))


def load(path):
    if hasattr(cv2, "imread"):
        return cv2.imread(path, cv2.IMREAD_GRAYSCALE)
    from PIL import Image
    return np.asarray(Image.open(path).convert("L"))


def fs_matrix(text, key):
    # Minimal reader for the rig.yml that surfgrasp writes (OpenCV FileStorage YAML), so that
    # builds without cv2.FileStorage work too; cv2.FileStorage is used when present.
    i = text.index("\n" + key + ":")
    rows = int(text[text.index("rows:", i) + 5:].split()[0])
    cols = int(text[text.index("cols:", i) + 5:].split()[0])
    d = text[text.index("data:", i) + 5:]
    d = d[d.index("[") + 1:d.index("]")]
    return np.array([float(v) for v in d.replace(",", " ").split()]).reshape(rows, cols)


text = open(os.path.join(base, m["rig"])).read()
K1, D1, K2, D2, R, T = (fs_matrix(text, k) for k in ["M1", "D1", "M2", "D2", "R", "T"])
P1 = K1 @ np.hstack([np.eye(3), np.zeros((3, 1))])
P2 = K2 @ np.hstack([R, T.reshape(3, 1)])
ext = cv2.SIFT_create() if a.method == "sift" else cv2.xfeatures2d.SURF_create(100)
bf = cv2.BFMatcher(cv2.NORM_L2)
tgt = load(os.path.join(base, m["target"]))
kt, dt = ext.detectAndCompute(tgt, None)
c = np.array([(tgt.shape[1] - 1) / 2.0, (tgt.shape[0] - 1) / 2.0, 1.0])


def centre_in(img):
    ks, ds = ext.detectAndCompute(img, None)
    if ds is None or len(ds) < 2:
        return None
    good = [p[0] for p in bf.knnMatch(dt, ds, k=2) if len(p) == 2 and p[0].distance < 0.8 * p[1].distance]
    if len(good) < a.min_inliers:
        return None
    src = np.float32([kt[g.queryIdx].pt for g in good])
    dst = np.float32([ks[g.trainIdx].pt for g in good])
    H, mask = cv2.findHomography(src, dst, cv2.RANSAC, 3.0)
    if H is None or mask.sum() < a.min_inliers:
        return None
    p = H @ c
    return p[:2] / p[2]


rows = []
for s in m["scenes"]:
    pl = centre_in(load(os.path.join(base, s["left"])))
    pr = centre_in(load(os.path.join(base, s["right"])))
    xyz = None
    if pl is not None and pr is not None:
        ul = cv2.undistortPoints(pl.reshape(1, 1, 2), K1, D1, P=K1)
        ur = cv2.undistortPoints(pr.reshape(1, 1, 2), K2, D2, P=K2)
        X = cv2.triangulatePoints(P1, P2, ul.reshape(2, 1), ur.reshape(2, 1))
        X = (X[:3] / X[3]).ravel()
        if X[2] > 0:
            xyz = X.tolist()
    err = None
    if xyz is not None and s["present"]:
        err = float(np.linalg.norm(np.array(xyz) - np.array(s["camera_xyz_m"])) * 1000)
    rows.append({"name": s["name"], "present": s["present"], "found": xyz is not None, "xyz": xyz, "error_mm": err,
                 "distance_m": s["distance_m"], "tilt_deg": s["tilt_deg"]})


def summary(name, sel):
    pres = [r for r in sel if r["present"]]
    found = [r for r in pres if r["found"]]
    fp = sum(1 for r in sel if not r["present"] and r["found"])
    e = sorted(r["error_mm"] for r in found)
    q = lambda p: float(np.percentile(e, p)) if e else float("nan")
    print("%-32s found %d/%d  false positives %d/%d  error mm median %.3f p95 %.3f max %.3f"
          % (name, len(found), len(pres), fp, len(sel) - len(pres), q(50), q(95), e[-1] if e else float("nan")))
    return {"present": len(pres), "found": len(found), "false_positives": fp, "median_mm": q(50), "p95_mm": q(95)}


res = {"method": a.method, "opencv": cv2.__version__, "summary": {
    "all": summary("all", rows),
    "tilt_le_50deg": summary("tilt_le_50deg", [r for r in rows if not r["present"] or r["tilt_deg"] <= 50]),
    "distance_le_0.6m": summary("distance_le_0.6m", [r for r in rows if not r["present"] or r["distance_m"] <= 0.6]),
}, "scenes": rows}
if a.out:
    json.dump(res, open(a.out, "w"), indent=1)
