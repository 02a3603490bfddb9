"""A ROS 2 peer made of Cyclone DDS (an independent DDS implementation): publishes stereo
pairs and camera_info the way a stereo driver does, and reads what the node publishes.
Every wait is bounded: a test fails, never hangs, when nothing arrives."""

import os
import re
import subprocess
import time

import cv2
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

import ros2_types as m

RELIABLE = Qos(
    Policy.Reliability.Reliable(duration(seconds=1)),
    Policy.History.KeepLast(50),
    Policy.DataRepresentation(use_cdrv0_representation=True),
)
LATCHED = Qos(
    Policy.Reliability.Reliable(duration(seconds=1)),
    Policy.Durability.TransientLocal,
    Policy.History.KeepLast(1),
    Policy.DataRepresentation(use_cdrv0_representation=True),
)


def rig_from_file(path):
    """(f, cx, cy, baseline) of a rectified OpenCV FileStorage rig (M1, T), read here with a
    regular expression, not by the project's parsers."""
    text = open(path).read()

    def data(key):
        block = re.search(key + r":.*?data: \[([^\]]*)\]", text, re.S).group(1)
        return [float(v) for v in block.split(",")]

    k = data("M1")
    t = data(r"\nT")
    return k[0], k[2], k[5], -t[0]


def camera_info(stamp, frame_id, size, f, cx, cy, tx):
    """sensor_msgs/CameraInfo of a rectified camera, P = [f 0 cx Tx; 0 f cy 0; 0 0 1 0]."""
    w, h = size
    return m.CameraInfo(
        header=m.Header(stamp=stamp, frame_id=frame_id),
        height=h,
        width=w,
        distortion_model="plumb_bob",
        d=[0.0] * 5,
        k=[f, 0, cx, 0, f, cy, 0, 0, 1],
        r=[1, 0, 0, 0, 1, 0, 0, 0, 1],
        p=[f, 0, cx, tx, 0, f, cy, 0, 0, 0, 1, 0],
        binning_x=0,
        binning_y=0,
        roi=m.RegionOfInterest(0, 0, 0, 0, False),
    )


def image_msg(stamp, frame_id, pixels, encoding="mono8"):
    """sensor_msgs/Image of a NumPy image (grey, or colour in the encoding's order)."""
    h, w = pixels.shape[:2]
    channels = 1 if pixels.ndim == 2 else pixels.shape[2]
    return m.Image(
        header=m.Header(stamp=stamp, frame_id=frame_id),
        height=h,
        width=w,
        encoding=encoding,
        is_bigendian=0,
        step=w * channels * pixels.itemsize,
        data=pixels.tobytes(),
    )


def load_gray(path):
    img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    assert img is not None, path
    return img


class Peer:
    """The test's side of the network, on one DDS domain."""

    def __init__(self, domain, node="surfgrasp", targets=("target",)):
        self.dp = DomainParticipant(domain)

        def writer(name, ty):
            return DataWriter(self.dp, Topic(self.dp, "rt" + name, ty), qos=RELIABLE)

        def reader(name, ty, qos=RELIABLE):
            return DataReader(self.dp, Topic(self.dp, "rt" + name, ty), qos=qos)

        self.images = [
            writer("/stereo/left/image_rect", m.Image),
            writer("/stereo/right/image_rect", m.Image),
        ]
        self.infos = [
            writer("/stereo/left/camera_info", m.CameraInfo),
            writer("/stereo/right/camera_info", m.CameraInfo),
        ]
        self.detections = reader(f"/{node}/detections", m.Detection3DArray)
        self.poses = {t: reader(f"/{node}/{t}/pose", m.PoseStamped) for t in targets}
        self.tf = reader("/tf", m.TFMessage)
        self.tf_static = reader("/tf_static", m.TFMessage, LATCHED)
        self.diagnostics = reader("/diagnostics", m.DiagnosticArray)
        self.seen = {"detections": [], "tf": [], "poses": {t: [] for t in targets}}

    def wait_matched(self, node_proc, timeout=60):
        """Waits until the node's subscriptions match every writer and its publishers our
        readers (the first messages before that would be lost)."""
        end = time.monotonic() + timeout
        writers = self.images + self.infos
        readers = [self.detections, self.diagnostics]
        while time.monotonic() < end:
            assert node_proc.poll() is None, "the node exited"
            w = all(x.get_publication_matched_status().current_count > 0 for x in writers)
            r = all(x.get_subscription_matched_status().current_count > 0 for x in readers)
            if w and r:
                return
            time.sleep(0.1)
        raise AssertionError("the node and the peer did not discover each other in time")

    def publish_pair(self, stamp, left, right, rig, encoding="mono8", frame="left_optical"):
        """The pair with its camera_info (`rig` = (f, cx, cy, baseline)), or the images
        alone when `rig` is None."""
        size = (left.shape[1], left.shape[0])
        if rig is not None:
            f, cx, cy, b = rig
            self.infos[0].write(camera_info(stamp, frame, size, f, cx, cy, 0.0))
            self.infos[1].write(camera_info(stamp, "right_optical", size, f, cx, cy, -f * b))
        self.images[0].write(image_msg(stamp, frame, left, encoding))
        self.images[1].write(image_msg(stamp, "right_optical", right, encoding))

    def drain(self):
        self.seen["detections"] += self.detections.take(N=100)
        self.seen["tf"] += self.tf.take(N=100)
        for t, r in self.poses.items():
            self.seen["poses"][t] += r.take(N=100)

    def detections_at(self, stamp, timeout):
        """The detection array stamped `stamp`, waiting up to `timeout` seconds."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.drain()
            for d in self.seen["detections"]:
                if d.header.stamp == stamp:
                    return d
            time.sleep(0.001)  # short: the latency script measures through this loop
        return None

    def diagnostics_when(self, done, timeout=10):
        """The newest diagnostics values once `done(values)` holds, or the last ones seen
        after `timeout` seconds (the caller's assertions then say what is missing)."""
        end = time.monotonic() + timeout
        while True:
            values = self.latest_diagnostics()
            if done(values) or time.monotonic() > end:
                return values

    def latest_diagnostics(self, timeout=10):
        """The newest diagnostics values as a dict."""
        end = time.monotonic() + timeout
        last = None
        while time.monotonic() < end:
            got = self.diagnostics.take(N=100)
            if got:
                last = got[-1]
                break
            time.sleep(0.05)
        assert last is not None, "no /diagnostics within the timeout"
        return {kv.key: kv.value for kv in last.status[0].values}


def start_node(binary, args, domain, log):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    return subprocess.Popen(
        [binary, *args], env=env, stdout=log, stderr=subprocess.STDOUT
    )
