#!/usr/bin/env python3
"""OpenCV by hand on the Middlebury crops that `crates/surfgrasp-synth/examples/middlebury_grid.rs`
lists: SIFT (or SURF with the non-free build) on the crop and on both full images, 2-NN ratio
test 0.8, cv2.findHomography (RANSAC, 3 px), at least 12 inliers in each image, the crop centre mapped
into both images, then the same triangulation for a rectified pair as Middlebury defines it:
Z = baseline f / (x_l - x_r + doffs).

    cargo run --release -p surfgrasp-synth --example middlebury_grid -- --crops-csv crops.csv
    python scripts/middlebury_opencv.py crops.csv [--method sift|surf] [--out opencv.json]

Prints per scene how many crops were found, how many within 1 % of the true depth, and the
median error; --out writes the per-crop results as JSON.
"""
import argparse
import csv
import json
import os
import statistics

import cv2
import numpy as np

ap = argparse.ArgumentParser()
ap.add_argument("crops")
ap.add_argument("--method", default="sift", choices=["sift", "surf"])
ap.add_argument("--data", default=os.environ.get("SURFGRASP_DATA", os.path.join(os.path.dirname(__file__), "..", "..", "shared", "data")))
ap.add_argument("--out")
a = ap.parse_args()

def load(path):
    if hasattr(cv2, "imread"):
        return cv2.imread(path, cv2.IMREAD_GRAYSCALE)
    # The peers' non-free OpenCV build has no imgcodecs: decode with Pillow.
    from PIL import Image
    return np.asarray(Image.open(path).convert("L"))


ext = cv2.SIFT_create() if a.method == "sift" else cv2.xfeatures2d.SURF_create(100)
rows = list(csv.DictReader(open(a.crops)))
bf = cv2.BFMatcher(cv2.NORM_L2)


def calib(path):
    kv = dict(l.strip().split("=", 1) for l in open(path) if "=" in l)
    cam0 = [float(v) for v in kv["cam0"].strip(" []").replace(";", " ").split()]
    return cam0[0], float(kv["baseline"].strip()) / 1000.0, float(kv["doffs"].strip())


def centre_in(kt, dt, ks, ds, c):
    if dt is None or len(dt) < 2:
        return None
    good = [m[0] for m in bf.knnMatch(dt, ds, k=2) if len(m) == 2 and m[0].distance < 0.8 * m[1].distance]
    if len(good) < 12:
        return None
    src = np.float32([kt[m.queryIdx].pt for m in good])
    dst = np.float32([ks[m.trainIdx].pt for m in good])
    H, mask = cv2.findHomography(src, dst, cv2.RANSAC, 3.0)
    if H is None or mask.sum() < 12:
        return None
    p = H @ np.array([c, c, 1.0])
    return p[:2] / p[2]


out, summary = [], {}
for scene in sorted({r["scene"] for r in rows}):
    d = os.path.join(a.data, "middlebury", "2014-Q", scene)
    f, b, doffs = calib(os.path.join(d, "calib.txt"))
    L = load(os.path.join(d, "im0.png"))
    R = load(os.path.join(d, "im1.png"))
    kl, dl = ext.detectAndCompute(L, None)
    kr, dr = ext.detectAndCompute(R, None)
    errs, n = [], 0
    for r in (r for r in rows if r["scene"] == scene):
        n += 1
        x0, y0, s = int(r["x0"]), int(r["y0"]), int(r["size"])
        kt, dt = ext.detectAndCompute(L[y0:y0 + s, x0:x0 + s], None)
        c = (s - 1) / 2.0
        pl, pr = centre_in(kt, dt, kl, dl, c), centre_in(kt, dt, kr, dr, c)
        z = None
        if pl is not None and pr is not None and pl[0] - pr[0] + doffs > 0:
            z = float(b * f / (pl[0] - pr[0] + doffs))
            errs.append(abs(z - float(r["true_z_m"])) / float(r["true_z_m"]) * 100)
        out.append({"scene": scene, "x0": x0, "y0": y0, "z_m": z})
    within = int(sum(e <= 1.0 for e in errs))
    med = statistics.median(errs) if errs else float("nan")
    summary[scene] = {"crops": n, "found": len(errs), "within_1pct": within, "median_err_pct": med}
    print("%-11s %s crops %d found %d within1%% %d median %.3f%%" % (scene, a.method, n, len(errs), within, med))
if a.out:
    json.dump({"method": a.method, "opencv": cv2.__version__, "summary": summary, "crops": out}, open(a.out, "w"), indent=1)
