#!/usr/bin/env python3
"""Calls detect + describe through the Python package 2 + N times on one image, for counting
Python's instructions over the Rust bench with callgrind (the difference between N and N = 0,
divided by N, is one call's count):

    valgrind --tool=callgrind python scripts/callgrind_python.py IMAGE N surf|detect
    valgrind --tool=callgrind target/release/surfgrasp --threads 1 bench --image IMAGE \\
        --runs 1 --threshold 400 --layers 5 --convention opencv        # and --runs N + 1

`surf` is SURF_create(400).detectAndCompute (cv2.KeyPoint objects included); `detect` the
native call underneath it. Both at 1 thread, as the bench line above.
"""

import sys

import cv2

import surfgrasp


def main():
    path, n, mode = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    img = cv2.imread(path, cv2.IMREAD_GRAYSCALE)
    surf = surfgrasp.SURF(400, 4, 3, False, False, threads=1)
    layers, t = surfgrasp.detector_settings(3, 400)
    if mode == "surf":
        def call():
            surf.detectAndCompute(img, None)
    else:
        def call():
            surfgrasp._native.detect(img, t, 4, layers, False, False, None, None, 1, True,
                                     "opencv")
    for _ in range(2 + n):
        call()


if __name__ == "__main__":
    main()
