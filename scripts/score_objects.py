#!/usr/bin/env python3
"""Scores located instances against a `synth --targets` set's truth: each instance matched
to the nearest true box of its target not yet matched, within 2 cm (as `eval` does); farther,
or with no box of its target left, a false positive. Reads one JSON line per scene, in the
manifest's order, with `objects: [{"target", "camera_xyz_m"}]` (`locate --pairs --json`, or
`scripts/opencv_objects.py`), and only scores the targets named (a catalogue may leave some of
the set's targets out: their boxes are then clutter that must not be reported).

    python3 scripts/score_objects.py SET/manifest.json FRAMES.jsonl t0,t1,t2,t3
"""
import json
import math
import statistics
import sys


def main():
    m = json.load(open(sys.argv[1]))
    frames = [json.loads(line) for line in open(sys.argv[2])]
    catalogue = sys.argv[3].split(",")
    present = found = false = others = 0
    errors, times = [], []
    for s, f in zip(m["scenes"], frames, strict=True):
        times.append(f["timing_ms"]["total"])
        boxes = s.get("objects", [])
        truth = [o for o in boxes if o["target"] in catalogue]
        others += len(boxes) - len(truth)
        present += len(truth)
        pairs = sorted((math.dist(o["camera_xyz_m"], t["camera_xyz_m"]), i, j)
                       for i, o in enumerate(f["objects"]) for j, t in enumerate(truth)
                       if o["target"] == t["target"])
        used_i, used_j = set(), set()
        for d, i, j in pairs:
            if d <= 0.02 and i not in used_i and j not in used_j:
                used_i.add(i)
                used_j.add(j)
                errors.append(d * 1e3)
        found += len(used_j)
        false += len(f["objects"]) - len(used_i)
    errors.sort()
    q = lambda p: errors[min(len(errors) - 1, int(p * len(errors)))] if errors else None
    print(json.dumps({"scenes": len(frames), "boxes": present, "found": found,
                      "recall": found / present if present else None, "false_positives": false,
                      "boxes_of_other_targets": others,
                      "error_mm": {"median": statistics.median(errors) if errors else None,
                                   "p95": q(0.95), "max": errors[-1] if errors else None},
                      "frame_ms_median": statistics.median(times)}))


if __name__ == "__main__":
    main()
