#!/usr/bin/env python3
"""OpenCV's own stereo calibration of chessboard image pairs, as a reference for
`surfgrasp calibrate stereo`.

For every image: cv2.findChessboardCorners (ADAPTIVE_THRESH | NORMALIZE_IMAGE), then
cv2.cornerSubPix (11x11 window, 30 iterations / 0.01 px). Pairs where the board is found in both
images are kept. Then:

- cv2.calibrateCamera per camera, default flags (k1 k2 p1 p2 k3; with --fix-k3, CALIB_FIX_K3
  here and in both stereoCalibrate calls, k3 held at 0), object points
  (i * square, j * square, 0) with i running along the columns;
- cv2.stereoCalibrate with CALIB_FIX_INTRINSIC on those intrinsics ("stereo_fix_intrinsic") and
  with CALIB_USE_INTRINSIC_GUESS, refining both cameras and R, T together ("stereo_joint");
- cv2.stereoRectify (CALIB_ZERO_DISPARITY) on the fixed-intrinsic R, T with alpha = -1
  ("rectify"), 0 ("rectify_alpha0") and 1 ("rectify_alpha1").

    python scripts/calib_opencv.py --left L1 L2 ... --right R1 R2 ... \
        --board 9x6 --square 0.025 [--out fixture.json]

--board gives the inner corners as COLSxROWS. The figures are printed as a summary and, with
--out, written as JSON (floats rounded to 9 significant digits, corners to 4 decimals). Corners
are kept in the order OpenCV returns them (null where the board was not found). Matrices are
flattened row-major. T and baseline_m are in the units of --square. Besides the figures, the
JSON holds the image paths, the indices of the pairs used, per-pair [left, right] RMS from
stereoCalibrate and the valid-pixel ROIs (x, y, w, h) from stereoRectify.
"""
import argparse
import json
import math
import sys

import cv2
import numpy as np

SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 30, 0.01)
FIND_FLAGS = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE


def load_gray(path):
    """An 8-bit greyscale image as a numpy array (cv2.imread, or PIL on builds without it)."""
    if hasattr(cv2, "imread"):
        img = cv2.imread(path, cv2.IMREAD_GRAYSCALE)
    else:
        from PIL import Image
        img = np.asarray(Image.open(path).convert("L"))
    if img is None:
        raise SystemExit(f"cannot read image {path}")
    return img


def find_corners(gray, board):
    """Sub-pixel chessboard corners (N x 1 x 2 float32) in OpenCV's order, or None."""
    found, corners = cv2.findChessboardCorners(gray, board, flags=FIND_FLAGS)
    if not found:
        return None
    return cv2.cornerSubPix(gray, corners, (11, 11), (-1, -1), SUBPIX_CRITERIA)


def board_points(board, square):
    """Object points (i * square, j * square, 0), i along the columns, in OpenCV corner order."""
    cols, rows = board
    pts = np.zeros((rows * cols, 3), np.float32)
    pts[:, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) * square
    return pts


def r9(x):
    """Round to 9 significant digits (recursively through lists)."""
    if isinstance(x, (list, tuple)):
        return [r9(v) for v in x]
    return float(f"{float(x):.9g}")


def flat(m):
    return r9(np.asarray(m, np.float64).ravel().tolist())


def intrinsics_dict(K, D):
    return {
        "fx": r9(K[0, 0]), "fy": r9(K[1, 1]), "cx": r9(K[0, 2]), "cy": r9(K[1, 2]),
        "distortion": flat(np.asarray(D).ravel()[:5]),
    }


def calibrate_mono(obj, img, size, flags=0):
    rms, K, D, _, _, _, _, per_view = cv2.calibrateCameraExtended(obj, img, size, None, None,
                                                                  flags=flags)
    out = intrinsics_dict(K, D)
    out["rms_px"] = r9(rms)
    out["per_view_rms_px"] = flat(per_view)
    return out, K, D


def stereo_figures(rms, R, T, per_view):
    rvec, _ = cv2.Rodrigues(R)
    return {
        "rms_px": r9(rms),
        "R": flat(R),
        "T": flat(T),
        "baseline_m": r9(np.linalg.norm(T)),
        "rotation_deg": r9(math.degrees(np.linalg.norm(rvec))),
        # [left, right] RMS per kept pair.
        "per_view_rms_px": r9(np.asarray(per_view, np.float64).reshape(-1, 2).tolist()),
    }


def calibrate_stereo(obj, img_l, img_r, K1, D1, K2, D2, size, flags):
    (rms, K1, D1, K2, D2, R, T, _, _, _, _, per_view) = cv2.stereoCalibrateExtended(
        obj, img_l, img_r, K1.copy(), D1.copy(), K2.copy(), D2.copy(), size,
        np.eye(3), np.zeros((3, 1)), flags=flags)
    return rms, K1, D1, K2, D2, R, T, per_view


def rectify(K1, D1, K2, D2, size, R, T, alpha):
    R1, R2, P1, P2, Q, roi1, roi2 = cv2.stereoRectify(
        K1, D1, K2, D2, size, R, T, flags=cv2.CALIB_ZERO_DISPARITY, alpha=alpha)
    return {"R1": flat(R1), "R2": flat(R2), "P1": flat(P1), "P2": flat(P2), "Q": flat(Q),
            "roi1": list(map(int, roi1)), "roi2": list(map(int, roi2))}


def dump_json(res, f):
    """Compact but diffable JSON: one line per top-level key, one line per image's corners."""
    def compact(v):
        return json.dumps(v, separators=(", ", ": "))

    items = []
    for key, val in res.items():
        if key == "corners":
            sides = ",\n".join(
                f'  {json.dumps(side)}: [\n' + ",\n".join("   " + compact(c) for c in cs) + "\n  ]"
                for side, cs in val.items())
            items.append(f' "corners": {{\n{sides}\n }}')
        else:
            items.append(f" {json.dumps(key)}: {compact(val)}")
    f.write("{\n" + ",\n".join(items) + "\n}\n")


def parse_board(text):
    try:
        cols, rows = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError("--board must be COLSxROWS, e.g. 9x6")
    return cols, rows


def summary(res):
    lines = [f"OpenCV {res['opencv_version']}, board {res['board']}, square {res['square_m']}, "
             f"image {res['image_size']}",
             f"found: left {sum(res['found']['left'])}/{len(res['found']['left'])}, "
             f"right {sum(res['found']['right'])}/{len(res['found']['right'])}, "
             f"pairs used {res['pairs_used']}"]
    for side in ("left", "right"):
        c = res[side]
        lines.append(f"{side}: fx {c['fx']:.4f} fy {c['fy']:.4f} cx {c['cx']:.4f} cy {c['cy']:.4f}"
                     f" dist {[round(v, 5) for v in c['distortion']]} rms {c['rms_px']:.4f} px")
    for key in ("stereo_fix_intrinsic", "stereo_joint"):
        s = res[key]
        lines.append(f"{key}: rms {s['rms_px']:.4f} px, T {[round(v, 6) for v in s['T']]}, "
                     f"baseline {s['baseline_m']:.6f}, rotation {s['rotation_deg']:.4f} deg")
    for side in ("left", "right"):
        c = res["stereo_joint"][side]
        lines.append(f"  joint {side}: fx {c['fx']:.4f} fy {c['fy']:.4f} cx {c['cx']:.4f} "
                     f"cy {c['cy']:.4f}")
    for key in ("rectify", "rectify_alpha0", "rectify_alpha1"):
        p2 = res[key]["P2"]
        lines.append(f"{key}: f {p2[0]:.4f} cx1 {res[key]['P1'][2]:.4f} cx2 {p2[2]:.4f} "
                     f"cy {p2[6]:.4f} Tx*f {p2[3]:.4f} roi1 {res[key]['roi1']} "
                     f"roi2 {res[key]['roi2']}")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--left", nargs="+", required=True, help="left images, in pair order")
    ap.add_argument("--right", nargs="+", required=True, help="right images, in pair order")
    ap.add_argument("--board", type=parse_board, required=True, help="inner corners COLSxROWS")
    ap.add_argument("--square", type=float, required=True, help="square size (e.g. metres)")
    ap.add_argument("--out", help="write the JSON here")
    ap.add_argument("--fix-k3", action="store_true", help="CALIB_FIX_K3 in every calibration")
    a = ap.parse_args(argv)
    k3 = cv2.CALIB_FIX_K3 if a.fix_k3 else 0
    if len(a.left) != len(a.right):
        ap.error("--left and --right need the same number of images")

    size = None
    corners = {"left": [], "right": []}
    for side, paths in (("left", a.left), ("right", a.right)):
        for path in paths:
            gray = load_gray(path)
            img_size = (gray.shape[1], gray.shape[0])
            if size is None:
                size = img_size
            elif img_size != size:
                raise SystemExit(f"{path}: size {img_size} differs from {size}")
            corners[side].append(find_corners(gray, a.board))

    keep = [i for i in range(len(a.left))
            if corners["left"][i] is not None and corners["right"][i] is not None]
    if len(keep) < 3:
        raise SystemExit(f"only {len(keep)} pairs with the board found in both images")
    obj = [board_points(a.board, a.square) for _ in keep]
    img_l = [corners["left"][i] for i in keep]
    img_r = [corners["right"][i] for i in keep]

    left, K1, D1 = calibrate_mono(obj, img_l, size, k3)
    right, K2, D2 = calibrate_mono(obj, img_r, size, k3)

    rms, _, _, _, _, R, T, pv = calibrate_stereo(obj, img_l, img_r, K1, D1, K2, D2, size,
                                                 cv2.CALIB_FIX_INTRINSIC | k3)
    fixed = stereo_figures(rms, R, T, pv)

    rms_j, K1j, D1j, K2j, D2j, Rj, Tj, pvj = calibrate_stereo(
        obj, img_l, img_r, K1, D1, K2, D2, size, cv2.CALIB_USE_INTRINSIC_GUESS | k3)
    joint = stereo_figures(rms_j, Rj, Tj, pvj)
    joint["left"] = intrinsics_dict(K1j, D1j)
    joint["right"] = intrinsics_dict(K2j, D2j)

    def corner_list(c):
        return None if c is None else [[round(float(x), 4), round(float(y), 4)]
                                       for x, y in c.reshape(-1, 2)]

    res = {
        "opencv_version": cv2.__version__,
        "fix_k3": a.fix_k3,
        "board": list(a.board),
        "square_m": a.square,
        "image_size": list(size),
        "images": {"left": a.left, "right": a.right},
        "found": {s: [c is not None for c in corners[s]] for s in corners},
        "pairs_used": keep,
        "left": left,
        "right": right,
        "stereo_fix_intrinsic": fixed,
        "stereo_joint": joint,
        "rectify": rectify(K1, D1, K2, D2, size, R, T, -1),
        "rectify_alpha0": rectify(K1, D1, K2, D2, size, R, T, 0),
        "rectify_alpha1": rectify(K1, D1, K2, D2, size, R, T, 1),
        "corners": {s: [corner_list(c) for c in corners[s]] for s in corners},
    }
    print(summary(res))
    if a.out:
        with open(a.out, "w") as f:
            dump_json(res, f)
        print(f"wrote {a.out}", file=sys.stderr)


if __name__ == "__main__":
    main()
