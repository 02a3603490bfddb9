#!/usr/bin/env python3
"""Resident memory of `surfgrasp locate --pairs -` over a long stream: the built-in sample's
pair fed N times on standard input (as a camera loop would), VmRSS sampled from /proc every
--every frames while the answers are read back. Prints one JSON object: the samples, the RSS
after the warm-up and at the end, and the growth between them.

    python3 scripts/stream_memory.py [--bin target/release/surfgrasp] [--frames 20000]
        [--warmup 1000] [--every 500] [--threads 2]
"""

import argparse
import json
import pathlib
import subprocess
import tempfile
import threading

ROOT = pathlib.Path(__file__).resolve().parents[1]


def rss_kb(pid):
    for line in open("/proc/%d/status" % pid):
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return None


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bin", default=str(ROOT / "target" / "release" / "surfgrasp"))
    ap.add_argument("--frames", type=int, default=20000)
    ap.add_argument("--warmup", type=int, default=1000)
    ap.add_argument("--every", type=int, default=500)
    ap.add_argument("--threads", type=int, default=2)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        d = pathlib.Path(d)
        subprocess.run([a.bin, "locate", "--save-sample", str(d)], check=True,
                       capture_output=True)
        subprocess.run([a.bin, "model", "build", str(d / "target.png"), "-o",
                        str(d / "t.model")], check=True, capture_output=True)
        p = subprocess.Popen([a.bin, "--threads", str(a.threads), "locate", "--target",
                              str(d / "t.model"), "--rig", str(d / "rig.yaml"), "--pairs", "-"],
                             cwd=d, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)

        def feed():
            for _ in range(a.frames):
                p.stdin.write("left.png right.png\n")
            p.stdin.close()

        threading.Thread(target=feed, daemon=True).start()
        samples, found = [], 0
        for i, line in enumerate(p.stdout, 1):
            found += '"found":true' in line
            if i % a.every == 0:
                samples.append((i, rss_kb(p.pid)))
        p.wait()
    after = next(kb for i, kb in samples if i >= a.warmup)
    end = samples[-1][1]
    print(json.dumps({"frames": a.frames, "found": found, "exit": p.returncode,
                      "rss_kb": samples, "rss_after_warmup_kb": after, "rss_end_kb": end,
                      "growth_kb": end - after}))


if __name__ == "__main__":
    main()
