"""The ROS 2 node against an independent DDS peer (Cyclone DDS): stereo pairs rendered by
`surfgrasp synth` go in with their camera_info, and the detections, poses and TF that come
back are held to the renderer's truth (manifest.json). Runs on loopback; every wait is
bounded.

Needs SURFGRASP_ROS2_BIN (the node) and SURFGRASP_BIN (the CLI, for `synth`)."""

import json
import math
import os
import random
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from dataclasses import dataclass
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import uint32

import peer
import ros2_types as m

NODE = os.environ.get("SURFGRASP_ROS2_BIN", "target/release/surfgrasp-ros2")
CLI = os.environ.get("SURFGRASP_BIN", "target/release/surfgrasp")
FACE = (0.12, 0.09)
BOX_DEPTH = 0.06


def domain():
    """A DDS domain of the test's own, so parallel runs do not hear each other."""
    return random.Random(os.getpid() * 7919 + time.time_ns()).randrange(100, 230)


@pytest.fixture(scope="module")
def scenes(tmp_path_factory):
    """Eight rendered scenes, two of them without the target (fixed seed)."""
    out = tmp_path_factory.mktemp("set")
    subprocess.run(
        [CLI, "synth", "--out", str(out), "--count", "8", "--seed", "11",
         "--distance", "0.35,0.6", "--max-tilt", "30", "--max-occlusion", "0",
         "--absent-fraction", "0.25"],
        check=True, stdout=subprocess.DEVNULL,
    )
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["target_size_m"] == list(FACE)
    present = [s for s in manifest["scenes"] if s["present"]]
    assert 0 < len(present) < len(manifest["scenes"]), "the set needs scenes with and without"
    return out, manifest


class Node:
    def __init__(self, tmp_path, args, targets=("target",)):
        self.domain = domain()
        self.log_path = tmp_path / "node.log"
        self.log = open(self.log_path, "w")
        self.proc = peer.start_node(NODE, args, self.domain, self.log)
        self.peer = peer.Peer(self.domain, targets=targets)
        self.peer.wait_matched(self.proc)

    def output(self):
        self.log.flush()
        return self.log_path.read_text()

    def close(self):
        """Stops the node as a launch system does (SIGTERM); whether it was still running
        and then stopped cleanly (exit status 0 within 10 s)."""
        alive = self.proc.poll() is None
        self.proc.terminate()
        try:
            clean = self.proc.wait(10) == 0
        except subprocess.TimeoutExpired:
            self.proc.kill()
            clean = False
        return alive and clean


@pytest.fixture
def node(tmp_path, scenes):
    out, _ = scenes
    n = Node(tmp_path, [
        "--target", str(out / "target.png"), "--target-size", "x".join(map(str, FACE)),
        "--box-depth", str(BOX_DEPTH), "--robot", str(out / "robot.yaml"),
        "--diagnostics-period", "0.2",
    ])
    yield n
    alive = n.close()
    assert alive, "the node died or did not stop cleanly:\n" + n.output()


def located(p, stamp, left, right, rig, encoding="mono8", tries=4):
    """Publishes the pair until its detections come back (best effort may lose a frame,
    and the node's first frame may precede its first camera_info)."""
    for _ in range(tries):
        p.publish_pair(stamp, left, right, rig, encoding)
        d = p.detections_at(stamp, timeout=15)
        if d is not None:
            return d
    raise AssertionError(f"no detections stamped {stamp}")


def angle_deg(q, truth_xyzw):
    dot = abs(q.x * truth_xyzw[0] + q.y * truth_xyzw[1] + q.z * truth_xyzw[2] + q.w * truth_xyzw[3])
    return math.degrees(2 * math.acos(min(1.0, dot)))


def dist_mm(p, xyz):
    return 1000 * math.dist((p.x, p.y, p.z), xyz)


def images(out, scene):
    return peer.load_gray(out / scene["left"]), peer.load_gray(out / scene["right"])


def test_detections_poses_and_tf_match_the_truth(node, scenes):
    out, manifest = scenes
    rig = peer.rig_from_file(out / manifest["rig"])
    p = node.peer
    for i, s in enumerate(manifest["scenes"]):
        stamp = m.Time(sec=1_700_000_000 + i, nanosec=123_456_789)
        left, right = images(out, s)
        d = located(p, stamp, left, right, rig)
        assert d.header.stamp == stamp and d.header.frame_id == "left_optical"
        if not s["present"]:
            assert d.detections == [], f"{s['name']}: the target is not in this scene"
            continue
        assert len(d.detections) == 1, s["name"]
        det = d.detections[0]
        hyp = det.results[0]
        assert hyp.hypothesis.class_id == "target"
        assert 0 < hyp.hypothesis.score <= 1
        pose = hyp.pose.pose
        assert dist_mm(pose.position, s["camera_xyz_m"]) < 1.0, s["name"]
        assert angle_deg(pose.orientation, s["camera_quaternion_xyzw"]) < 1.0, s["name"]
        cov = np.array(hyp.pose.covariance).reshape(6, 6)
        assert (np.diag(cov) > 0).all() and np.allclose(cov, cov.T)
        # One-sigma position uncertainty below 5 mm at these distances: a real fit's.
        assert np.sqrt(np.diag(cov)[:3]).max() < 0.005
        assert (det.bbox.size.x, det.bbox.size.y, det.bbox.size.z) == (*FACE, BOX_DEPTH)
        assert det.header.stamp == stamp and det.id != ""
        # The robot-frame pose for MoveIt, and the instance's TF frame, of the same stamp.
        end = time.monotonic() + 10
        while time.monotonic() < end:
            p.drain()
            poses = [q for q in p.seen["poses"]["target"] if q.header.stamp == stamp]
            tfs = [t for msg in p.seen["tf"] for t in msg.transforms if t.header.stamp == stamp]
            if poses and tfs:
                break
            time.sleep(0.02)
        assert poses, f"{s['name']}: no pose on /surfgrasp/target/pose"
        assert poses[0].header.frame_id == "base_link"
        assert dist_mm(poses[0].pose.position, s["robot_xyz_m"]) < 1.0
        # Its orientation: the face's in the robot frame, R_mount R_face.
        mount = robot_rotation(out / manifest["robot"])
        want = mount @ rotation_matrix(m.Quaternion(*s["camera_quaternion_xyzw"]))
        got_r = rotation_matrix(poses[0].pose.orientation)
        turn = math.degrees(math.acos(min(1.0, (np.trace(want.T @ got_r) - 1) / 2)))
        assert turn < 1.0, f"{s['name']}: robot-frame orientation off by {turn:.2f} degrees"
        assert len(tfs) == 1 and tfs[0].child_frame_id == f"target_{det.id}"
        assert tfs[0].header.frame_id == "left_optical"
        assert dist_mm(tfs[0].transform.translation, s["camera_xyz_m"]) < 1.0
    # The camera mount on /tf_static carries the camera truth to the robot truth.
    mounts = p.tf_static.take(N=10)
    assert mounts, "no camera mount on /tf_static"
    t = mounts[-1].transforms[0]
    assert (t.header.frame_id, t.child_frame_id) == ("base_link", "left_optical")
    q, v = t.transform.rotation, t.transform.translation
    rot = rotation_matrix(q)
    for s in manifest["scenes"]:
        if s["present"]:
            robot = rot @ np.array(s["camera_xyz_m"]) + np.array([v.x, v.y, v.z])
            assert np.abs(robot - s["robot_xyz_m"]).max() < 1e-9


def robot_rotation(path):
    """The rotation of a robot file written by `synth` (`matrix: [[...], ...]`), read here
    with the standard library rather than the project's parser."""
    import ast
    import re

    text = Path(path).read_text()
    return np.array(ast.literal_eval(re.search(r"matrix:\s*(\[\[.*?\]\])", text, re.S).group(1)))


def rotation_matrix(q):
    x, y, z, w = q.x, q.y, q.z, q.w
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def test_every_encoding_gives_the_same_position(node, scenes):
    out, manifest = scenes
    rig = peer.rig_from_file(out / manifest["rig"])
    s = next(s for s in manifest["scenes"] if s["present"])
    left, right = images(out, s)
    colour = lambda g, n: np.repeat(g[:, :, None], n, axis=2)
    variants = {
        "mono8": (left, right),
        "mono16": (left.astype(np.uint16) * 257, right.astype(np.uint16) * 257),
        "rgb8": (colour(left, 3), colour(right, 3)),
        "bgr8": (colour(left, 3), colour(right, 3)),
        "rgba8": (colour(left, 4), colour(right, 4)),
        "bgra8": (colour(left, 4), colour(right, 4)),
    }
    for i, (enc, (l, r)) in enumerate(variants.items()):
        stamp = m.Time(sec=1_800_000_000 + i, nanosec=0)
        d = located(node.peer, stamp, l, r, rig, enc)
        assert len(d.detections) == 1, enc
        pos = d.detections[0].results[0].pose.pose.position
        assert dist_mm(pos, s["camera_xyz_m"]) < 1.0, enc


def test_bad_messages_are_survived_and_counted(tmp_path, scenes):
    out, manifest = scenes
    params = tmp_path / "params.yaml"
    params.write_text(
        "surfgrasp:\n  ros__parameters:\n"
        f"    target: [{out / 'target.png'}]\n"
        "    diagnostics_period: 0.2\n    sync_slop: 0.005\n"
    )
    n = Node(tmp_path, ["--params-file", str(params)])
    try:
        p = n.peer
        rig = peer.rig_from_file(out / manifest["rig"])
        s = next(s for s in manifest["scenes"] if s["present"])
        left, right = images(out, s)
        stamp = lambda i: m.Time(sec=1_900_000_000 + i, nanosec=0)
        good = located(p, stamp(0), left, right, rig)
        assert len(good.detections) == 1
        f, cx, cy, b = rig
        size = (left.shape[1], left.shape[0])

        def bad_images(i, l_msg, r_msg):
            t = stamp(i)
            p.infos[0].write(peer.camera_info(t, "left_optical", size, f, cx, cy, 0.0))
            p.infos[1].write(peer.camera_info(t, "right_optical", size, f, cx, cy, -f * b))
            l_msg.header.stamp = r_msg.header.stamp = t
            p.images[0].write(l_msg)
            p.images[1].write(r_msg)

        img = lambda g, enc="mono8": peer.image_msg(stamp(0), "left_optical", g, enc)
        wrong_step = img(left)
        wrong_step.step = left.shape[1] - 1
        unknown = img(left)
        unknown.encoding = "yuv422_yuy2"
        empty = img(left)
        empty.width = empty.height = empty.step = 0
        empty.data = []
        short = img(left)
        short.data = short.data[: len(short.data) // 2]
        bad_images(1, wrong_step, img(right))
        bad_images(2, unknown, img(right))
        bad_images(3, empty, img(right))
        bad_images(4, short, img(right))
        bad_images(5, img(left), img(right[: right.shape[0] // 2]))  # sizes differ
        # camera_info with NaN, then with zeros: the frame cannot be located.
        for i, ruin in [(6, lambda c: c.k.__setitem__(0, float("nan"))),
                        (7, lambda c: c.p.__setitem__(0, 0.0))]:
            t = stamp(i)
            ci = peer.camera_info(t, "right_optical", size, f, cx, cy, -f * b)
            ruin(ci)
            p.infos[0].write(peer.camera_info(t, "left_optical", size, f, cx, cy, 0.0))
            p.infos[1].write(ci)
            p.images[0].write(peer.image_msg(t, "left_optical", left))
            p.images[1].write(peer.image_msg(t, "right_optical", right))
            time.sleep(0.3)
        # A message that is not an Image at all (another layout under Image's type name):
        # undecodable, counted, skipped.
        garbage = DataWriterFor(p, "/stereo/left/image_rect", NotAnImage)
        end = time.monotonic() + 30
        while garbage.get_publication_matched_status().current_count == 0:
            assert time.monotonic() < end, "the node never matched the second writer"
            time.sleep(0.05)
        # Matched on our side need not mean on the node's yet: send it a few times.
        for _ in range(5):
            garbage.write(NotAnImage(header=m.Header(stamp(9), "x"), height=4))
            time.sleep(0.2)
        for i in range(1, 8):
            assert p.detections_at(stamp(i), timeout=0.5) is None, f"bad frame {i} gave a result"
        # Still running, and a good frame is still located.
        again = located(p, stamp(8), left, right, rig)
        assert len(again.detections) == 1
        assert dist_mm(again.detections[0].results[0].pose.pose.position, s["camera_xyz_m"]) < 1.0
        # Diagnostics come every 0.2 s; wait for one that counts every frame above.
        diag = p.diagnostics_when(
            lambda d: int(d["bad_messages"]) >= 8 and int(d["frames_found"]) >= 2)
        assert int(diag["bad_messages"]) >= 8, (diag, n.output())
        assert int(diag["frames_skipped"]) >= 7, diag
        assert int(diag["frames_found"]) >= 2, diag
        assert "warning:" in n.output()
        assert "/stereo/left/image_rect: cannot decode a message" in n.output()
    finally:
        alive = n.close()
    assert alive, "the node died or did not stop cleanly:\n" + n.output()
    assert "panicked" not in n.output()


@dataclass
class NotAnImage(IdlStruct, typename="sensor_msgs::msg::dds_::Image_"):
    header: m.Header
    height: uint32


def DataWriterFor(p, name, ty):
    from cyclonedds.pub import DataWriter
    from cyclonedds.topic import Topic

    return DataWriter(p.dp, Topic(p.dp, "rt" + name, ty), qos=peer.RELIABLE)


def test_slop_pairs_near_stamps_and_a_flood_keeps_the_newest(tmp_path, scenes):
    out, manifest = scenes
    n = Node(tmp_path, ["--target", str(out / "target.png"), "--sync-slop", "0.005",
                        "--diagnostics-period", "0.2"])
    try:
        p = n.peer
        rig = peer.rig_from_file(out / manifest["rig"])
        f, cx, cy, b = rig
        s = next(s for s in manifest["scenes"] if s["present"])
        left, right = images(out, s)
        size = (left.shape[1], left.shape[0])
        located(p, m.Time(2_000_000_000, 0), left, right, rig)
        # Right 3 ms after left: within the slop, paired, reported with the left stamp.
        for tries in range(4):
            t_left, t_right = m.Time(2_000_000_001, tries), m.Time(2_000_000_001, 3_000_000 + tries)
            p.infos[0].write(peer.camera_info(t_left, "left_optical", size, f, cx, cy, 0.0))
            p.infos[1].write(peer.camera_info(t_right, "right_optical", size, f, cx, cy, -f * b))
            p.images[0].write(peer.image_msg(t_left, "left_optical", left))
            p.images[1].write(peer.image_msg(t_right, "right_optical", right))
            d = p.detections_at(t_left, timeout=10)
            if d is not None:
                break
        assert d is not None and len(d.detections) == 1
        # 8 ms apart: outside the slop, never paired.
        t_left, t_right = m.Time(2_000_000_002, 0), m.Time(2_000_000_002, 8_000_000)
        p.images[0].write(peer.image_msg(t_left, "left_optical", left))
        p.images[1].write(peer.image_msg(t_right, "right_optical", right))
        assert p.detections_at(t_left, timeout=2) is None
        # A flood, faster than frames are located: waiting frames are replaced (dropped),
        # the newest is always located, and the node keeps up.
        before = p.latest_diagnostics()
        stamps = [m.Time(2_000_000_100 + i, 0) for i in range(30)]
        for t in stamps:
            p.publish_pair(t, left, right, rig)
        assert p.detections_at(stamps[-1], timeout=20) is not None, "the newest frame was lost"
        # Wait for a report in which every received frame is either located or dropped.
        def counts(d):
            return [int(d[k]) - int(before[k])
                    for k in ("frames_received", "frames_processed", "frames_dropped")]

        diag = p.diagnostics_when(lambda d: counts(d)[0] >= 25 and sum(counts(d)[1:]) == counts(d)[0])
        received, processed, dropped = counts(diag)
        assert received >= 25, diag
        assert dropped > 0 and processed + dropped == received, diag
    finally:
        alive = n.close()
    assert alive, "the node died or did not stop cleanly:\n" + n.output()


def test_the_overlay_is_drawn_while_someone_reads_it(node, scenes):
    out, manifest = scenes
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic

    p = node.peer
    reader = DataReader(p.dp, Topic(p.dp, "rt/surfgrasp/overlay", m.Image), qos=peer.RELIABLE)
    rig = peer.rig_from_file(out / manifest["rig"])
    s = next(s for s in manifest["scenes"] if s["present"])
    left, right = images(out, s)
    time.sleep(1.0)  # the node looks for overlay readers with its diagnostics (0.2 s)
    got = None
    for i in range(4):
        stamp = m.Time(2_130_000_000 + i, 0)
        located(p, stamp, left, right, rig)
        end = time.monotonic() + 5
        while got is None and time.monotonic() < end:
            got = next((o for o in reader.take(N=10) if o.header.stamp == stamp), None)
            time.sleep(0.05)
        if got is not None:
            break
    assert got is not None, "no overlay while subscribed"
    assert (got.width, got.height, got.encoding) == (left.shape[1], left.shape[0], "rgb8")
    img = np.array(got.data, dtype=np.uint8).reshape(got.height, got.width, 3)
    grey = (img[:, :, 0] == img[:, :, 1]) & (img[:, :, 1] == img[:, :, 2])
    assert (~grey).sum() > 200, "nothing drawn"
    # Where nothing is drawn, the overlay is the left image.
    assert (img[grey][:, 0] == left[grey]).mean() > 0.99


def test_several_targets_with_the_rig_file(tmp_path):
    """Every instance of two targets, each reported with its name, and each target's nearest
    instance on its own pose topic; the rig from --rig, no camera_info published; reliable
    subscriptions."""
    out = tmp_path / "set"
    subprocess.run(
        [CLI, "synth", "--out", str(out), "--count", "4", "--seed", "4", "--targets", "2",
         "--instances-max", "2", "--distance", "0.35,0.6", "--max-tilt", "30",
         "--absent-fraction", "0"],
        check=True, stdout=subprocess.DEVNULL,
    )
    manifest = json.loads((out / "manifest.json").read_text())
    names = [t["name"] for t in manifest["targets"]]
    size = "x".join(map(str, manifest["target_size_m"]))
    n = Node(tmp_path, ["--targets", str(out / "targets"), "--rig", str(out / "rig.yml"),
                        "--robot", str(out / "robot.yaml"), "--target-size", size,
                        "--reliable"],
             targets=names)
    try:
        p = n.peer
        boxes = 0
        for i, s in enumerate(manifest["scenes"]):
            stamp = m.Time(sec=2_140_000_000 + i, nanosec=0)
            left, right = images(out, s)
            d = located(p, stamp, left, right, None)
            truth = s["objects"]
            boxes += len(truth)
            assert len(d.detections) == len(truth), s["name"]
            for obj in truth:
                near = [x for x in d.detections
                        if x.results[0].hypothesis.class_id == obj["target"]
                        and dist_mm(x.results[0].pose.pose.position, obj["camera_xyz_m"]) < 1.0]
                assert len(near) == 1, f"{s['name']}: {obj['target']} at {obj['camera_xyz_m']}"
                q = near[0].results[0].pose.pose.orientation
                assert angle_deg(q, obj["camera_quaternion_xyzw"]) < 1.0
            assert len({x.id for x in d.detections}) == len(truth), "ids are distinct"
            # Each target's pose topic: its nearest true instance, in the robot frame.
            end = time.monotonic() + 10
            want = {t for t in names if any(o["target"] == t for o in truth)}
            while time.monotonic() < end:
                p.drain()
                got = {t: [q for q in p.seen["poses"][t] if q.header.stamp == stamp]
                       for t in names}
                if all(got[t] for t in want):
                    break
                time.sleep(0.02)
            for t in names:
                if t not in want:
                    assert not got[t], f"{s['name']}: a pose for {t}, which is not there"
                    continue
                nearest = min((o for o in truth if o["target"] == t),
                              key=lambda o: math.dist(o["camera_xyz_m"], (0, 0, 0)))
                assert dist_mm(got[t][0].pose.position, nearest["robot_xyz_m"]) < 1.0
        assert boxes > len(manifest["scenes"]), "the set has scenes with several boxes"
    finally:
        alive = n.close()
    assert alive, "the node died or did not stop cleanly:\n" + n.output()


def test_a_video_is_tracked_and_stays_on_the_truth(tmp_path):
    """A rendered video through the node, frame by frame: the library's stream runs inside
    it, so frames after a found one are tracked, and every found position is the truth's."""
    out = tmp_path / "video"
    subprocess.run([CLI, "synth", "--out", str(out), "--sequence", "16"], check=True,
                   stdout=subprocess.DEVNULL)
    manifest = json.loads((out / "manifest.json").read_text())
    size = "x".join(map(str, manifest["target_size_m"]))
    n = Node(tmp_path, ["--target", str(out / "target.png"), "--rig", str(out / "rig.yml"),
                        "--target-size", size, "--max-instances", "1",
                        "--diagnostics-period", "0.2"])
    try:
        p = n.peer
        found = 0
        for i, s in enumerate(manifest["scenes"]):
            stamp = m.Time(sec=2_145_000_000 + i, nanosec=0)
            left, right = images(out, s)
            d = located(p, stamp, left, right, None)
            if not s["present"]:
                assert d.detections == [], s["name"]
                continue
            if d.detections:
                found += 1
                pos = d.detections[0].results[0].pose.pose.position
                assert dist_mm(pos, s["camera_xyz_m"]) < 1.0, s["name"]
        present = sum(s["present"] for s in manifest["scenes"])
        assert found == present, f"{found} of {present} frames with the target found"
        diag = p.diagnostics_when(lambda d: int(d["frames_processed"]) >= len(manifest["scenes"]))
        # Only the first frame and the first after the target re-enters need a full search
        # (one more allowed: tracking may fall back).
        assert int(diag["frames_tracked"]) >= found - 3, diag
    finally:
        alive = n.close()
    assert alive, "the node died or did not stop cleanly:\n" + n.output()


def shifted(img, dx):
    """`img` moved `dx` pixels along x (negative: to the left), the uncovered columns black."""
    out = np.zeros_like(img)
    if dx < 0:
        out[:, :dx] = img[:, -dx:]
    else:
        out[:, dx:] = img[:, :img.shape[1] - dx]
    return out


def test_the_track_moves_by_the_time_between_stamps(tmp_path):
    """The built-in sample moved 10 px every 0.1 s, the pairs of 0.3-0.7 s never sent (as
    when the node's slot drops them): the node predicts by the left images' stamps, so the
    pair of 0.8 s is tracked too (predicted one frame on, it would fall 50 px short and be
    searched in full). Each position is where `surfgrasp locate` puts the same pair."""
    sample = tmp_path / "sample"
    subprocess.run([CLI, "locate", "--save-sample", str(sample)], check=True,
                   stdout=subprocess.DEVNULL)
    size = "x".join(map(str, json.loads((sample / "truth.json").read_text())["target_size_m"]))
    args = ["--target", str(sample / "target.png"), "--rig", str(sample / "rig.yaml"),
            "--target-size", size]
    left, right = peer.load_gray(sample / "left.png"), peer.load_gray(sample / "right.png")
    n = Node(tmp_path, args + ["--max-instances", "1", "--diagnostics-period", "0.2"])
    try:
        p = n.peer
        stamps = [0.0, 0.1, 0.2, 0.8]
        for k, t in enumerate(stamps):
            dx = -round(100 * t)
            l, r = shifted(left, dx), shifted(right, dx)
            d = located(p, m.Time(sec=2_000_000_200, nanosec=round(t * 1e9)), l, r, None)
            assert len(d.detections) == 1, f"at {t} s"
            for name, img in (("l%d.png" % k, l), ("r%d.png" % k, r)):
                peer.cv2.imwrite(str(tmp_path / name), img)
            alone = json.loads(subprocess.run(
                [CLI, "locate", *args, "--left", str(tmp_path / ("l%d.png" % k)), "--right",
                 str(tmp_path / ("r%d.png" % k)), "--max-instances", "1", "--json"],
                check=True, capture_output=True, text=True).stdout)
            pos = d.detections[0].results[0].pose.pose.position
            assert dist_mm(pos, alone["camera_xyz_m"]) < 0.5, f"at {t} s"
        diag = p.diagnostics_when(lambda d: int(d["frames_processed"]) >= len(stamps))
        assert int(diag["frames_tracked"]) == 3, diag
    finally:
        alive = n.close()
    assert alive, "the node died or did not stop cleanly:\n" + n.output()
