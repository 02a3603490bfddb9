#!/usr/bin/env python3
"""Writes the images of the speed-vs-area table in docs/measurements.md: one 4096x3072 mosaic
of real photos from ../shared/data (640x480 centre crops of the Oxford graf, boat, bikes, leuven first images and
the Middlebury 2014-Q left views, at native resolution, tiled in turn), and its top-left crops of 0.3, 1, 3 and
12 Mpx. Native-resolution tiles keep the texture density of real photos, so the keypoint count
grows with the area as it would with a larger sensor, unlike an upsampled image.

Usage: python make_scaling_images.py OUT_DIR [DATA_DIR]   (needs Pillow, e.g. the peers' venv)
"""
import os
import sys

from PIL import Image

SIZES = [(640, 480), (1152, 864), (2048, 1536), (4096, 3072)]


def main():
    out = sys.argv[1]
    data = sys.argv[2] if len(sys.argv) > 2 else os.path.join(
        os.path.dirname(__file__), "..", "..", "shared", "data")
    data = os.environ.get("SURFGRASP_DATA", data)
    tiles = [os.path.join(data, "oxford", s, "img1.png") for s in ("graf", "boat", "bikes", "leuven")]
    tiles += [os.path.join(data, "middlebury", "2014-Q", s, "im0.png")
              for s in ("Adirondack", "Motorcycle", "Playtable")]
    tiles = [Image.open(t).convert("L") for t in tiles if os.path.exists(t)]
    if not tiles:
        sys.exit(f"error: {data}: no source photos found")
    tw, th = SIZES[0]
    crops = []
    for t in tiles:
        x0, y0 = (t.width - tw) // 2, (t.height - th) // 2
        crops.append(t.crop((x0, y0, x0 + tw, y0 + th)))
    W, H = SIZES[-1]
    canvas = Image.new("L", (W, H))
    # Each row starts two photos further on, so that no two neighbouring tiles repeat.
    for r, y in enumerate(range(0, H, th)):
        for c, x in enumerate(range(0, W, tw)):
            canvas.paste(crops[(c + 2 * r) % len(crops)], (x, y))
    os.makedirs(out, exist_ok=True)
    for w, h in SIZES:
        path = os.path.join(out, f"mosaic_{w}x{h}.png")
        canvas.crop((0, 0, w, h)).save(path)
        print(path)


if __name__ == "__main__":
    main()
