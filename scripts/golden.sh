#!/usr/bin/env bash
# Golden outputs of the surfgrasp command line, to check that a refactor changes no output.
#
#   scripts/golden.sh BINARY OUTDIR          capture: run a fixed list of cases with BINARY
#   scripts/golden.sh --compare DIR_A DIR_B  diff two captures, one verdict per file;
#                                            exit 1 on any difference (0 when identical)
#
# Typical use:
#   scripts/golden.sh target/release/surfgrasp /work/golden/before
#   ... refactor, rebuild ...
#   scripts/golden.sh target/release/surfgrasp /work/golden/after
#   scripts/golden.sh --compare /work/golden/before /work/golden/after
#
# What a capture holds (OUTDIR is emptied first):
#   cases.tsv        one line per case: name, expected outcome (ok / fail), exit status,
#                    stdout kind, the command (the binary shown as `surfgrasp`)
#   NAME.json        stdout when it is one JSON object (normalised, see below)
#   NAME.jsonl       stdout when it is JSON lines (`locate --pairs`), one normalised object a line
#   NAME.txt         stdout when it is human-readable text (timings scrubbed), if non-empty
#   NAME.stderr      stderr (timings scrubbed), when non-empty: error messages, warnings
#   files.sha256     sha256 of every file the run wrote or generated in the work folder
#                    (images, overlays, plots, .npy, models, YAML rigs, manifests, reports,
#                    the generated inputs); JSON files are hashed in their normalised form
#   files/           copies of the text artifacts (JSON normalised; YAML, CSV, lists, models)
#   _meta/           binary hash, runtime, work folder: informational, never compared
#
# Normalisation (python3, standard library only): every object key named `timing_ms`, ending in
# `_ms` (`time_ms`, `median_ms`, ...), named `time_s`, `elapsed*`, `seconds` or ending in
# `_seconds` is removed at any depth; everything else is kept, values compared exactly (floats
# round-trip bit for bit through Python's repr). Text gets `<N> ms` / `<N> s` durations replaced by
# `<T>` and `time:` lines (detect's text summary) replaced by `time: <T>`.
#
# Determinism of paths: every case runs with the working directory $GOLDEN_WORK (default
# /tmp/golden-work, deleted and recreated) and names its files relatively: `data` there is a
# symlink to the shared data ($SURFGRASP_DATA, default /work/shared/data), `fixtures` a copy of
# fixtures/calib, `inputs` inputs generated here (a Middlebury crop, a
# mask, a 16-bit image, robot point pairs, broken files), `out`, `sample`, `synth` what the
# binary writes. Paths recorded in the JSON are therefore the same for every capture. Two
# captures must not run at the same time with the same GOLDEN_WORK.
#
# Every case runs with `--threads 2`. Cases expected to succeed must exit 0, error cases must
# exit non-zero; a case that does otherwise is reported and makes the capture exit 1 (its output
# is still recorded). A capture takes about 1.5 minutes on 2 cores (see _meta/info.txt).
set -u -o pipefail

PY_HELPER=$(cat <<'PYEOF'
import hashlib, json, os, re, shutil, struct, sys, zlib

# ---- normalisation -----------------------------------------------------------------------
def volatile(key):
    return (key == "timing_ms" or key.endswith("_ms") or key == "time_s" or key == "seconds"
            or key.endswith("_seconds") or key.startswith("elapsed"))

def strip(v):
    if isinstance(v, dict):
        return {k: strip(x) for k, x in v.items() if not volatile(k)}
    if isinstance(v, list):
        return [strip(x) for x in v]
    return v

DURATION = re.compile(r"(?<![\w.])[0-9]+(?:\.[0-9]+)?(?:e-?[0-9]+)? ?(?:ms|s)\b")
def scrub_text(text):
    out = []
    for line in text.splitlines(True):
        if line.startswith("time:"):
            line = "time: <T>\n"
        out.append(DURATION.sub("<T>", line))
    return "".join(out)

def classify(raw):
    """('json', text) | ('jsonl', text) | ('text', text) for a command's stdout."""
    text = raw.decode("utf-8", "replace")
    if not text.strip():
        return "empty", ""
    try:
        return "json", json.dumps(strip(json.loads(text)), indent=1, ensure_ascii=False) + "\n"
    except ValueError:
        pass
    lines = [l for l in text.splitlines() if l.strip()]
    try:
        docs = [json.loads(l) for l in lines]
        if all(isinstance(d, dict) for d in docs):
            return "jsonl", "".join(json.dumps(strip(d), ensure_ascii=False) + "\n" for d in docs)
    except ValueError:
        pass
    return "text", scrub_text(text)

def cmd_stdout(raw_path, base):
    kind, text = classify(open(raw_path, "rb").read())
    if kind != "empty":
        with open(base + "." + {"json": "json", "jsonl": "jsonl", "text": "txt"}[kind], "w") as f:
            f.write(text)
    print(kind)

def cmd_stderr(raw_path, dst):
    text = open(raw_path, "rb").read().decode("utf-8", "replace")
    if text:
        with open(dst, "w") as f:
            f.write(scrub_text(text))

TEXT_EXT = (".yml", ".yaml", ".csv", ".txt", ".xml", ".model")
def cmd_files(work, outdir):
    """sha256 of every file under work (not following the data symlink), copies of text ones."""
    rows = []
    for root, dirs, files in os.walk(work):
        dirs[:] = sorted(d for d in dirs if not os.path.islink(os.path.join(root, d)))
        for name in sorted(files):
            p = os.path.join(root, name)
            if os.path.islink(p) or name == ".golden-work":
                continue
            rel = os.path.relpath(p, work)
            data = open(p, "rb").read()
            dst = os.path.join(outdir, "files", rel)
            if name.endswith(".json"):
                kind, text = classify(data)
                data = text.encode()
                os.makedirs(os.path.dirname(dst), exist_ok=True)
                open(dst, "wb").write(data)
            elif name.endswith(TEXT_EXT):
                os.makedirs(os.path.dirname(dst), exist_ok=True)
                shutil.copyfile(p, dst)
            rows.append("%s  %s\n" % (hashlib.sha256(data).hexdigest(), rel))
    rows.sort(key=lambda r: r[66:])
    open(os.path.join(outdir, "files.sha256"), "w").write("".join(rows))

# ---- generated inputs (minimal PNG codec: 8-bit, non-interlaced) ---------------------------
def read_png(path):
    data = open(path, "rb").read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", path
    pos, idat, hdr = 8, [], None
    while pos < len(data):
        n, = struct.unpack(">I", data[pos:pos + 4])
        t, body = data[pos + 4:pos + 8], data[pos + 8:pos + 8 + n]
        pos += 12 + n
        if t == b"IHDR":
            hdr = struct.unpack(">IIBBBBB", body)
        elif t == b"IDAT":
            idat.append(body)
        elif t == b"IEND":
            break
    w, h, depth, ctype, _, _, interlace = hdr
    bpp = {0: 1, 2: 3, 4: 2, 6: 4}[ctype]
    assert depth == 8 and interlace == 0, (path, hdr)
    stride, raw, rows, prev, p = w * bpp, zlib.decompress(b"".join(idat)), [], None, 0
    prev = bytearray(stride)
    for _ in range(h):
        f, line = raw[p], bytearray(raw[p + 1:p + 1 + stride])
        p += 1 + stride
        for i in range(stride):
            a = line[i - bpp] if i >= bpp else 0
            b = prev[i]
            c = prev[i - bpp] if i >= bpp else 0
            if f == 1: line[i] = (line[i] + a) & 255
            elif f == 2: line[i] = (line[i] + b) & 255
            elif f == 3: line[i] = (line[i] + ((a + b) >> 1)) & 255
            elif f == 4:
                pa, pb, pc = abs(b - c), abs(a - c), abs(a + b - 2 * c)
                line[i] = (line[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        rows.append(line)
        prev = line
    return w, h, ctype, bpp, rows

def write_png(path, w, h, ctype, depth, rows):
    def chunk(t, body):
        return struct.pack(">I", len(body)) + t + body + struct.pack(">I", zlib.crc32(t + body))
    raw = b"".join(b"\x00" + bytes(r) for r in rows)
    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, depth, ctype, 0, 0, 0))
                + chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b""))

def cmd_crop(src, x0, y0, cw, ch, dst):
    x0, y0, cw, ch = int(x0), int(y0), int(cw), int(ch)
    w, h, ctype, bpp, rows = read_png(src)
    out = [r[x0 * bpp:(x0 + cw) * bpp] for r in rows[y0:y0 + ch]]
    write_png(dst, cw, ch, ctype, 8, out)

def cmd_luma16(src, dst):
    """The image's Rec. 601 luma as a 16-bit grey PNG (exercises 16-bit decoding)."""
    w, h, ctype, bpp, rows = read_png(src)
    out = []
    for r in rows:
        line = bytearray()
        for x in range(w):
            px = r[x * bpp:(x + 1) * bpp]
            y = px[0] if bpp < 3 else (299 * px[0] + 587 * px[1] + 114 * px[2]) / 1000.0
            line += struct.pack(">H", int(round(y * 257)))
        out.append(line)
    write_png(dst, w, h, 0, 16, out)

def cmd_mask(w, h, dst):
    """Grey mask: the left half and a centre square non-zero."""
    w, h = int(w), int(h)
    rows = [bytearray(255 if x < w // 2 or (abs(x - w * 3 // 4) < w // 8 and abs(y - h // 2) < h // 8)
                      else 0 for x in range(w)) for y in range(h)]
    write_png(dst, w, h, 0, 8, rows)

def robot_truth(c):
    return (-c[2] + 0.379, c[0] + 0.035, -c[1] - 0.325)

def write_csv(dst, rows):
    with open(dst, "w") as f:
        f.write("cam_x,cam_y,cam_z,robot_x,robot_y,robot_z\n")
        for c, r in rows:
            f.write(",".join(repr(float(v)) for v in (*c, *r)) + "\n")

def fixed_pairs():
    """The tests' twelve pairs (cli_calibrate.rs): +-1 mm wobble, data rows 4 and 10 mistyped."""
    rows = []
    for i in range(12):
        c = (-0.15 + 0.027 * i, 0.1 * ((i % 3) - 1.0), 0.3 + 0.1 * (i % 4))
        wob = [(((i * k) % 5) - 2.0) * 0.0005 for k in (7, 3, 11)]
        r = [a + b for a, b in zip(robot_truth(c), wob)]
        if i == 3: r[1] = -r[1]
        if i == 9: r[2] += 0.1
        rows.append((c, r))
    return rows

def cmd_robot_csvs(outdir):
    rows = fixed_pairs()
    write_csv(os.path.join(outdir, "robot_pairs.csv"), rows)
    mirror = [(c, (r[0], r[1], -r[2])) for i, (c, r) in enumerate(rows) if i not in (3, 9)]
    write_csv(os.path.join(outdir, "robot_pairs_mirror.csv"), mirror)
    write_csv(os.path.join(outdir, "robot_pairs_two.csv"), rows[:2])

def cmd_robot_csv_from_report(report, dst):
    """Measured camera points of an eval report against the scenes' true robot points."""
    v = json.load(open(report))
    write_csv(dst, [(s["camera_m"], s["truth_robot_m"]) for s in v["scenes"]
                    if s.get("camera_m") and s.get("truth_robot_m")])

def cmd_pair_list(manifest, dst):
    """A `locate --pairs` list of every scene of a synth manifest (paths relative to the list)."""
    v = json.load(open(manifest))
    with open(dst, "w") as f:
        f.write("# every scene of %s\n" % os.path.basename(os.path.dirname(manifest)))
        for s in v["scenes"]:
            f.write("%s %s\n" % (s["left"], s["right"]))

# ---- comparison ---------------------------------------------------------------------------
def listing(d):
    out = set()
    for root, dirs, files in os.walk(d):
        rel_root = os.path.relpath(root, d)
        if rel_root.split(os.sep)[0] in ("_meta", "files"):
            continue
        for n in files:
            out.add(os.path.normpath(os.path.join(rel_root, n)))
    return out

def json_diffs(a, b, path="$", out=None, limit=8):
    out = [] if out is None else out
    if len(out) >= limit:
        return out
    if isinstance(a, dict) and isinstance(b, dict):
        for k in list(a) + [k for k in b if k not in a]:
            if k not in b: out.append("%s.%s: only in A" % (path, k))
            elif k not in a: out.append("%s.%s: only in B" % (path, k))
            else: json_diffs(a[k], b[k], "%s.%s" % (path, k), out, limit)
            if len(out) >= limit: break
        if len(out) < limit and list(a) != list(b) and set(a) == set(b):
            out.append("%s: same keys, different order" % path)
    elif isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            out.append("%s: %d items in A, %d in B" % (path, len(a), len(b)))
        for i, (x, y) in enumerate(zip(a, b)):
            json_diffs(x, y, "%s[%d]" % (path, i), out, limit)
            if len(out) >= limit: break
    elif a != b or type(a) != type(b):
        sa, sb = json.dumps(a)[:100], json.dumps(b)[:100]
        out.append("%s: %s (A) vs %s (B)" % (path, sa, sb))
    return out

def detail(pa, pb, rel):
    ta, tb = open(pa, "rb").read(), open(pb, "rb").read()
    if rel.endswith(".json"):
        try:
            return json_diffs(json.loads(ta), json.loads(tb))
        except ValueError:
            pass
    if rel.endswith(".jsonl"):
        la, lb = ta.decode().splitlines(), tb.decode().splitlines()
        out = [] if len(la) == len(lb) else ["%d lines in A, %d in B" % (len(la), len(lb))]
        for i, (x, y) in enumerate(zip(la, lb)):
            if x != y:
                out += ["line %d: %s" % (i + 1, d) for d in json_diffs(json.loads(x), json.loads(y))]
            if len(out) >= 8: break
        return out[:8]
    import difflib
    d = list(difflib.unified_diff(ta.decode("utf-8", "replace").splitlines(),
                                  tb.decode("utf-8", "replace").splitlines(), "A", "B", lineterm="", n=0))
    return d[2:14]

def cmd_compare(da, db):
    names = sorted(listing(da) | listing(db))
    bad = total = nfiles = 0
    for rel in names:
        pa, pb = os.path.join(da, rel), os.path.join(db, rel)
        if not os.path.exists(pa) or not os.path.exists(pb):
            total += 1; bad += 1
            print("%-9s %s" % ("ONLY IN " + ("B" if os.path.exists(pb) else "A"), rel))
            continue
        if rel == "files.sha256":
            ha = dict(reversed(l.rstrip("\n").split("  ", 1)) for l in open(pa) if l.strip())
            hb = dict(reversed(l.rstrip("\n").split("  ", 1)) for l in open(pb) if l.strip())
            nfiles = len(set(ha) | set(hb))
            for f in sorted(set(ha) | set(hb)):
                if f not in hb: v = "ONLY IN A"
                elif f not in ha: v = "ONLY IN B"
                elif ha[f] != hb[f]: v = "DIFFERS"
                else: continue
                bad += 1
                print("%-9s file %s" % (v, f))
                ca, cb = os.path.join(da, "files", f), os.path.join(db, "files", f)
                if v == "DIFFERS" and os.path.exists(ca) and os.path.exists(cb):
                    for line in detail(ca, cb, f):
                        print("          " + line)
            same = len(set(ha) & set(hb)) - sum(1 for f in set(ha) & set(hb) if ha[f] != hb[f])
            print("%-9s files.sha256: %d of %d written files identical" % (
                "same" if ha == hb else "DIFFERS", same, len(set(ha) | set(hb))))
            continue
        total += 1
        if open(pa, "rb").read() == open(pb, "rb").read():
            print("%-9s %s" % ("same", rel))
            continue
        bad += 1
        print("%-9s %s" % ("DIFFERS", rel))
        for line in detail(pa, pb, rel):
            print("          " + line)
    print()
    if bad:
        print("RESULT: DIFFERENT: %d difference(s) (%d capture files, %d written-file hashes compared): %s vs %s"
              % (bad, total, nfiles, da, db))
        sys.exit(1)
    print("RESULT: identical: %d capture files and %d written-file hashes equal: %s vs %s"
          % (total, nfiles, da, db))

if __name__ == "__main__":
    cmd, args = sys.argv[1], sys.argv[2:]
    {"stdout": cmd_stdout, "stderr": cmd_stderr, "files": cmd_files, "crop": cmd_crop,
     "luma16": cmd_luma16, "mask": cmd_mask, "robot-csvs": cmd_robot_csvs,
     "robot-csv-from-report": cmd_robot_csv_from_report, "pair-list": cmd_pair_list,
     "compare": cmd_compare}[cmd](*args)
PYEOF
)

py() { python3 -c "$PY_HELPER" "$@"; }

usage() {
    sed -n '2,12p' "$0" | sed 's/^# \{0,1\}//'
    exit 2
}

if [[ ${1:-} == --compare ]]; then
    [[ $# -eq 3 && -d $2 && -d $3 ]] || usage
    py compare "$2" "$3"
    exit $?
fi
[[ $# -eq 2 ]] || usage

BIN=$(realpath "$1") || exit 2
[[ -x $BIN ]] || { echo "golden.sh: $1 is not an executable" >&2; exit 2; }
mkdir -p "$2" && OUT=$(realpath "$2") || exit 2
REPO=$(realpath "$(dirname "$0")/..")
DATA=$(realpath "${SURFGRASP_DATA:-/work/shared/data}")
WORK=${GOLDEN_WORK:-/tmp/golden-work}
case $OUT/ in "$(realpath -m "$WORK")"/*) echo "golden.sh: OUTDIR must not lie inside $WORK" >&2; exit 2;; esac
for d in opencv-box oxford/graf oxford/boat middlebury/2014-Q/Adirondack middlebury/2014-Q/Motorcycle opencv-stereo-chessboard; do
    [[ -d $DATA/$d ]] || { echo "golden.sh: missing data folder $DATA/$d" >&2; exit 2; }
done

# Refuse to empty a folder that is not a previous capture / work folder of this script.
if [[ -n $(ls -A "$OUT") && ! -f $OUT/cases.tsv ]]; then
    echo "golden.sh: $OUT is neither empty nor a previous capture; not touching it" >&2; exit 2
fi
if [[ -e $WORK && ! -f $WORK/.golden-work ]]; then
    echo "golden.sh: $WORK exists and is not a golden.sh work folder; not touching it" >&2; exit 2
fi

START=$(date +%s.%N)
rm -rf "$WORK" && mkdir -p "$WORK" && : >"$WORK/.golden-work" || exit 2
find "$OUT" -mindepth 1 -delete
mkdir -p "$OUT/_meta"
TMP=$(mktemp -d) || exit 2
trap 'rm -rf "$TMP"' EXIT
ln -s "$DATA" "$WORK/data"
mkdir -p "$WORK/fixtures" "$WORK/inputs" "$WORK"/out/{detect,match,models,locate,eval,calib}
cp "$REPO"/fixtures/calib/{left.yaml,right.yaml,rig.xml,intrinsics.yml,extrinsics.yml} "$WORK/fixtures/"
printf 'case\texpect\texit\tstdout\tcommand\n' >"$OUT/cases.tsv"
UNEXPECTED=0
declare -A SEEN=()

# _case ok|fail NAME [--stdin FILE] ARGS...: run `BINARY --threads 2 ARGS...` in $WORK.
_case() {
    local expect=$1 name=$2 stdin=/dev/null rc kind
    shift 2
    if [[ ${1:-} == --stdin ]]; then stdin=$2; shift 2; fi
    [[ -z ${SEEN[$name]:-} ]] || { echo "golden.sh: duplicate case $name" >&2; exit 2; }
    SEEN[$name]=1
    (cd "$WORK" && exec "$BIN" --threads 2 "$@" <"$stdin" >"$TMP/out" 2>"$TMP/err")
    rc=$?
    kind=$(py stdout "$TMP/out" "$OUT/$name") || { echo "golden.sh: $name: cannot normalise stdout" >&2; exit 2; }
    py stderr "$TMP/err" "$OUT/$name.stderr"
    printf '%s\t%s\t%s\t%s\tsurfgrasp --threads 2 %s%s\n' "$name" "$expect" "$rc" "$kind" "$*" \
        "$([[ $stdin != /dev/null ]] && echo " < $stdin")" >>"$OUT/cases.tsv"
    if { [[ $expect == ok ]] && ((rc != 0)); } || { [[ $expect == fail ]] && ((rc == 0)); }; then
        echo "golden.sh: UNEXPECTED: $name expected $expect, exit $rc: $(head -c 300 "$TMP/err")" >&2
        UNEXPECTED=$((UNEXPECTED + 1))
    fi
    printf '%-52s exit %s  %s\n' "$name" "$rc" "$kind"
}
run() { _case ok "$@"; }
fail() { _case fail "$@"; }
# gen COMMAND...: a generated input; must succeed.
gen() { (cd "$WORK" && "$@") || { echo "golden.sh: generating inputs failed: $*" >&2; exit 2; }; }

BOX=data/opencv-box/box.png
SCENE=data/opencv-box/box_in_scene.png
CB=data/opencv-stereo-chessboard
MB=data/middlebury/2014-Q

# ---- generated inputs ---------------------------------------------------------------------
gen py crop $MB/Adirondack/im0.png 72 168 128 128 inputs/adirondack_crop.png   # as crates/surfgrasp-cli/tests/cli/locate.rs
gen py crop $MB/Motorcycle/im0.png 312 168 128 128 inputs/motorcycle_crop.png
gen py luma16 $MB/Adirondack/im0.png inputs/adirondack_16bit.png
gen py mask 512 384 inputs/box_in_scene_mask.png
gen py robot-csvs inputs
gen sh -c 'printf "this is not an image\n" >inputs/not_an_image.png; : >inputs/empty.png'
gen sh -c 'printf "{\"not\": 1}\n" >inputs/bad_manifest.json'

# ---- detect -------------------------------------------------------------------------------
run detect_sample detect --json
run detect_sample_text detect
run detect_box detect $BOX --json
run detect_box_in_scene detect $SCENE --json
run detect_box_in_scene_text detect $SCENE
run detect_box_in_scene_upright detect $SCENE --json --upright
run detect_box_in_scene_extended detect $SCENE --json --extended
run detect_box_in_scene_max200 detect $SCENE --json --max-keypoints 200
run detect_box_in_scene_npy_overlay detect $SCENE --json --descriptors out/detect/box_in_scene.npy --overlay out/detect/box_in_scene_overlay.png
run detect_box_in_scene_ext_upright_npy detect $SCENE --json --extended --upright --max-keypoints 50 --threshold 50 --descriptors out/detect/box_in_scene_ext_upright.npy
run detect_box_in_scene_mask detect $SCENE --json --mask inputs/box_in_scene_mask.png
run detect_box_in_scene_params detect $SCENE --json --threshold 400 --octaves 3 --layers 3 --initial-step 2
run detect_graf_img1 detect data/oxford/graf/img1.png --json
run detect_boat_img1 detect data/oxford/boat/img1.png --json --descriptors out/detect/boat_img1.npy
run detect_chessboard_jpeg detect $CB/left01.jpg --json
run detect_16bit detect inputs/adirondack_16bit.png --json

# ---- match and model ----------------------------------------------------------------------
run match_box match $BOX $SCENE --json
run match_box_text match $BOX $SCENE
run match_box_overlay match $BOX $SCENE --json --overlay out/match/box_overlay.png
run match_box_options match $BOX $SCENE --json --cross-check --no-laplacian-gate --ratio 0.7 --ransac-threshold 2 --seed 5 --min-inliers 20
run model_build_box model build $BOX -o out/models/box.model --target-size 0.20x0.14
run match_box_model match out/models/box.model $SCENE --json --overlay out/match/box_model_overlay.png
run model_build_box_upright model build $BOX -o out/models/box_upright.model --upright --extended --max-keypoints 500 --threshold 200
run match_box_model_upright match out/models/box_upright.model $SCENE --json
run match_graf_1_3 match data/oxford/graf/img1.png data/oxford/graf/img3.png --json
run match_boat_1_3 match data/oxford/boat/img1.png data/oxford/boat/img3.png --json
run match_not_found match $BOX data/oxford/graf/img1.png --json

# ---- locate: the built-in sample ----------------------------------------------------------
run locate_sample locate --json
run locate_sample_text locate
run locate_sample_paper locate --json --method paper
run locate_sample_homography locate --json --centre homography
run locate_sample_overlay locate --json --overlay out/locate/sample_overlay.png
run locate_sample_size_depth locate --json --target-size 0.10x0.075 --box-depth 0.04
run locate_sample_options locate --json --upright --cross-check --ratio 0.7 --max-epipolar-px 1 --no-upsampled-retry
run locate_save_sample locate --json --save-sample sample

# ---- locate: the sample's files through the file path -------------------------------------
S=(--target sample/target.png --left sample/left.png --right sample/right.png)
gen sh -c 'grep -v "^  fx: 800.0$" sample/rig.yaml >inputs/rig_nofx.yaml'
gen sh -c 'sed "0,/fx: 800.0/s//fx: .nan/" sample/rig.yaml >inputs/rig_nan.yaml'
gen sh -c 'sed "0,/fy: 800.0/s//fy: -800.0/" sample/rig.yaml >inputs/rig_negative_fy.yaml'
gen sh -c 'cat >inputs/sample_rig_opencv.yml' <<'EOF'
%YAML:1.0
---
M1: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 800., 0., 319.5, 0., 800., 239.5, 0., 0., 1. ]
D1: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ 0., 0., 0., 0., 0. ]
M2: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 800., 0., 319.5, 0., 800., 239.5, 0., 0., 1. ]
D2: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ 0., 0., 0., 0., 0. ]
R: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1., 0., 0., 0., 1., 0., 0., 0., 1. ]
T: !!opencv-matrix
   rows: 3
   cols: 1
   dt: d
   data: [ -0.06, 0., 0. ]
EOF
run locate_files locate --json "${S[@]}" --rig sample/rig.yaml
run locate_files_text locate "${S[@]}" --rig sample/rig.yaml --robot sample/robot.yaml
run locate_files_robot locate --json "${S[@]}" --rig sample/rig.yaml --robot sample/robot.yaml
run locate_files_pose_overlay locate --json "${S[@]}" --rig sample/rig.yaml --robot sample/robot.yaml --target-size 0.12x0.09 --box-depth 0.06 --overlay out/locate/files_overlay.png
run locate_files_pose_camera_frame locate --json "${S[@]}" --rig sample/rig.yaml --target-size 0.12x0.09 --box-depth 0.06
run locate_files_paper locate --json "${S[@]}" --rig sample/rig.yaml --robot sample/robot.yaml --method paper
run locate_files_homography locate --json "${S[@]}" --rig sample/rig.yaml --centre homography
run locate_files_opencv_rig locate --json "${S[@]}" --rig inputs/sample_rig_opencv.yml --robot sample/robot.yaml
run locate_files_opencv_xml_rig locate --json "${S[@]}" --rig fixtures/rig.xml
run locate_files_opencv_two_file_rig locate --json "${S[@]}" --rig fixtures/intrinsics.yml --rig fixtures/extrinsics.yml
run locate_files_ros_rig locate --json "${S[@]}" --rig fixtures/left.yaml --rig fixtures/right.yaml
run locate_files_only_in_left locate --json --target sample/target.png --left sample/left.png --right $CB/right01.jpg --rig sample/rig.yaml
run model_build_sample model build sample/target.png -o out/models/sample.model --target-size 0.12x0.09
run locate_files_model locate --json --target out/models/sample.model --left sample/left.png --right sample/right.png --rig sample/rig.yaml --robot sample/robot.yaml --box-depth 0.06
run locate_files_same_image locate --json --target sample/target.png --left sample/left.png --right sample/left.png --rig sample/rig.yaml
run locate_files_swapped locate --json --target sample/target.png --left sample/right.png --right sample/left.png --rig sample/rig.yaml

# ---- locate --pairs -----------------------------------------------------------------------
gen sh -c 'printf "left.png right.png\n# a comment\n\nleft.png left.png\nright.png left.png\n  left.png\tright.png  \n" >sample/pairs.txt'
gen sh -c 'printf "left.png right.png\nleft.png missing.png\nleft.png right.png\n" >sample/pairs_missing.txt'
gen sh -c 'printf "left.png right.png\nleft.png\n" >sample/pairs_bad.txt'
gen sh -c 'printf "sample/left.png sample/right.png\nsample/right.png sample/left.png\n" >inputs/pairs_stdin.txt'
run locate_pairs_sample locate --target out/models/sample.model --rig sample/rig.yaml --robot sample/robot.yaml --pairs sample/pairs.txt
run locate_pairs_stdin --stdin inputs/pairs_stdin.txt locate --target sample/target.png --rig sample/rig.yaml --pairs -
fail locate_pairs_missing_image locate --target sample/target.png --rig sample/rig.yaml --pairs sample/pairs_missing.txt

# ---- locate: Middlebury 2014-Q through calib.txt (as crates/surfgrasp-cli/tests/cli/locate.rs) -----------------
MBA=(--left $MB/Adirondack/im0.png --right $MB/Adirondack/im1.png --rig $MB/Adirondack/calib.txt)
run locate_middlebury_adirondack locate --json --target inputs/adirondack_crop.png "${MBA[@]}"
run locate_middlebury_adirondack_homography locate --json --target inputs/adirondack_crop.png "${MBA[@]}" --centre homography
run locate_middlebury_adirondack_paper locate --json --target inputs/adirondack_crop.png "${MBA[@]}" --method paper
run locate_middlebury_motorcycle locate --json --target inputs/motorcycle_crop.png --left $MB/Motorcycle/im0.png --right $MB/Motorcycle/im1.png --rig $MB/Motorcycle/calib.txt

# ---- synth and eval -----------------------------------------------------------------------
run synth_paper synth --out synth/paper --preset paper --json
run synth_random synth --out synth/random --count 6 --seed 3 --json
run synth_options_text synth --out synth/options --count 3 --seed 11 --distance 0.3,0.5 --max-tilt 30 --max-occlusion 0.1 --absent-fraction 0.34 --noise 0 --blur 0.3 --face-width 0.1 --box-depth 0.05
run synth_far synth --out synth/far --count 6 --seed 1 --distance 0.8,1.0 --absent-fraction 0 --json
run synth_calib synth --out synth/calib --count 4 --seed 7 --distortion=-0.25,0.08,0.001,-0.0005,0 --right-rotation 1.5 --calibration-views 6 --json
run eval_paper eval synth/paper/manifest.json --json
run eval_paper_method_paper eval synth/paper/manifest.json --json --method paper
run eval_paper_text eval synth/paper/manifest.json
run eval_paper_report eval synth/paper/manifest.json --json --report out/eval/paper_report
run eval_random_report eval synth/random/manifest.json --json --report out/eval/random_report
run eval_random_homography eval synth/random/manifest.json --json --centre homography
run eval_random_no_retry eval synth/random/manifest.json --json --no-upsampled-retry
run eval_far eval synth/far/manifest.json --json
run eval_far_no_retry eval synth/far/manifest.json --json --no-upsampled-retry
run eval_options eval synth/options/manifest.json --json
run eval_calib_true_rig eval synth/calib/manifest.json --json
gen py pair-list synth/paper/manifest.json synth/paper/pairs.txt
gen py pair-list synth/random/manifest.json synth/random/pairs.txt
gen py pair-list synth/far/manifest.json synth/far/pairs.txt
run locate_pairs_paper_set locate --target synth/paper/target.png --target-size 0.12x0.09 --box-depth 0.06 --rig synth/paper/rig.yml --robot synth/paper/robot.yaml --pairs synth/paper/pairs.txt
run locate_pairs_random_set locate --target synth/random/target.png --rig synth/random/rig.yml --robot synth/random/robot.yaml --pairs synth/random/pairs.txt
run locate_pairs_far_set locate --target synth/far/target.png --target-size 0.12x0.09 --rig synth/far/rig.yml --robot synth/far/robot.yaml --pairs synth/far/pairs.txt
run locate_pairs_far_set_no_retry locate --target synth/far/target.png --rig synth/far/rig.yml --pairs synth/far/pairs.txt --no-upsampled-retry

# ---- calibrate stereo ---------------------------------------------------------------------
CBL=() CBR=()
for n in 01 02 03 04 05 06 07 08 09 11 12 13 14; do CBL+=($CB/left$n.jpg); CBR+=($CB/right$n.jpg); done
run calibrate_stereo_opencv calibrate stereo --left "${CBL[@]}" --right "${CBR[@]}" --board 9x6 --square 0.025 --json -o out/calib/opencv_rig.yml --report out/calib/opencv_report
run calibrate_stereo_opencv_fixk3_alpha0 calibrate stereo --left "${CBL[@]}" --right "${CBR[@]}" --board 9x6 --square 0.025 --json --fix-k3 --alpha 0 -o out/calib/opencv_rig_fixk3.yml
run calibrate_stereo_rejected_view_text calibrate stereo --left "${CBL[@]:0:5}" sample/left.png --right "${CBR[@]:0:5}" sample/right.png --board 9x6 --square 0.025 -o out/calib/opencv_rig_5.yml
mapfile -t SCL < <(cd "$WORK" && printf '%s\n' synth/calib/calibration/left_*.png)
mapfile -t SCR < <(cd "$WORK" && printf '%s\n' synth/calib/calibration/right_*.png)
run calibrate_stereo_synth calibrate stereo --left "${SCL[@]}" --right "${SCR[@]}" --board 9x6 --square 0.02 --json -o out/calib/synth_rig.yml
run eval_calib_calibrated_rig eval synth/calib/manifest.json --json --rig out/calib/synth_rig.yml

# ---- calibrate robot ----------------------------------------------------------------------
gen py robot-csv-from-report out/eval/paper_report/report.json inputs/robot_pairs_from_eval.csv
run calibrate_robot_fixed calibrate robot --pairs inputs/robot_pairs.csv -o out/calib/robot_fixed.yaml --json
run calibrate_robot_fixed_text calibrate robot --pairs inputs/robot_pairs.csv -o out/calib/robot_fixed_text.yaml --threshold 0.002
run calibrate_robot_from_eval calibrate robot --pairs inputs/robot_pairs_from_eval.csv -o out/calib/robot_from_eval.yaml --json
run locate_files_calibrated_robot locate --json "${S[@]}" --rig sample/rig.yaml --robot out/calib/robot_fixed.yaml

# ---- error cases (stderr and exit status recorded) ----------------------------------------
gen sh -c 'head -c 100000 out/models/box.model >inputs/corrupt.model'
fail err_detect_missing detect inputs/missing.png
fail err_detect_empty detect inputs/empty.png
fail err_detect_not_an_image detect inputs/not_an_image.png
fail err_detect_octaves_0 detect $BOX --octaves 0
fail err_detect_threshold_nan detect $BOX --threshold NaN
fail err_match_corrupt_model match inputs/corrupt.model $SCENE --json
fail err_match_scene_not_an_image match $BOX inputs/not_an_image.png
fail err_model_bad_target_size model build $BOX -o out/models/never.model --target-size 0.2x-1
fail err_locate_rig_missing_fx locate "${S[@]}" --rig inputs/rig_nofx.yaml
fail err_locate_rig_nan locate "${S[@]}" --rig inputs/rig_nan.yaml
fail err_locate_rig_negative_fy locate "${S[@]}" --rig inputs/rig_negative_fy.yaml
fail err_locate_rig_missing_file locate "${S[@]}" --rig inputs/no_such_rig.yaml
fail err_locate_missing_left locate --target sample/target.png --left inputs/nope.png --right sample/right.png --rig sample/rig.yaml
fail err_locate_wrong_size locate --target sample/target.png --left sample/left.png --right $SCENE --rig sample/rig.yaml
fail err_locate_half_inputs locate --target sample/target.png --left sample/left.png
fail err_locate_target_size_format locate --target-size 0.12 --json
fail err_locate_negative_epipolar locate --max-epipolar-px=-1
fail err_locate_bad_method locate --method nope
fail err_locate_pairs_bad_line locate --target sample/target.png --rig sample/rig.yaml --pairs sample/pairs_bad.txt
fail err_eval_missing_manifest eval inputs/nonexistent/manifest.json
fail err_eval_bad_manifest eval inputs/bad_manifest.json
fail err_synth_bad_distance synth --out out/never --distance 1.0,0.5
fail err_synth_bad_distortion synth --out out/never --distortion 0.1,0.2
fail err_calibrate_stereo_unequal calibrate stereo --left "${CBL[@]:0:3}" --right "${CBR[@]:0:2}" --board 9x6 --square 0.025 -o out/calib/never.yml
fail err_calibrate_stereo_no_output_dir calibrate stereo --left "${CBL[@]:0:3}" --right "${CBR[@]:0:3}" --board 9x6 --square 0.025 -o out/no_such_dir/rig.yml
fail err_calibrate_robot_mirror calibrate robot --pairs inputs/robot_pairs_mirror.csv -o out/calib/never_mirror.yaml --json
fail err_calibrate_robot_two_pairs calibrate robot --pairs inputs/robot_pairs_two.csv -o out/calib/never_two.yaml
fail err_unknown_subcommand frobnicate

# ---- written files ------------------------------------------------------------------------
py files "$WORK" "$OUT" || { echo "golden.sh: hashing the written files failed" >&2; exit 2; }
END=$(date +%s.%N)
NCASES=$(($(wc -l <"$OUT/cases.tsv") - 1))
NFILES=$(wc -l <"$OUT/files.sha256")
{
    echo "binary: $BIN"
    echo "binary sha256: $(sha256sum "$BIN" | cut -d' ' -f1)"
    echo "work folder: $WORK"
    echo "data: $DATA"
    echo "cases: $NCASES, files hashed: $NFILES, unexpected outcomes: $UNEXPECTED"
    printf 'runtime: %.1f s\n' "$(echo "$END - $START" | bc)"
    echo "date: $(date -u +%FT%TZ)"
} >"$OUT/_meta/info.txt"
cat "$OUT/_meta/info.txt"
if ((UNEXPECTED)); then
    echo "golden.sh: $UNEXPECTED case(s) did not exit as expected (see above)" >&2
    exit 1
fi
