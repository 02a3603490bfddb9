"""Rig.load reads every format `locate --rig` reads; the baseline checked against the file as
OpenCV's own FileStorage (or the file's plain numbers) gives it."""

import re

import numpy as np
import pytest

import surfgrasp
from conftest import REPO

cv2 = pytest.importorskip("cv2")
CALIB = REPO / "fixtures" / "calib"


def _opencv_baseline(path):
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    t = fs.getNode("T").mat()
    fs.release()
    return float(np.linalg.norm(t))


def test_opencv_xml_one_file():
    rig = surfgrasp.Rig.load(CALIB / "rig.xml")
    assert rig.baseline_m == pytest.approx(_opencv_baseline(CALIB / "rig.xml"), rel=1e-9)


def test_opencv_yaml_intrinsics_then_extrinsics():
    rig = surfgrasp.Rig.load(CALIB / "intrinsics.yml", CALIB / "extrinsics.yml")
    assert rig.baseline_m == pytest.approx(_opencv_baseline(CALIB / "extrinsics.yml"), rel=1e-9)


def test_ros_camera_info_left_then_right():
    rig = surfgrasp.Rig.load(CALIB / "left.yaml", CALIB / "right.yaml")
    text = (CALIB / "right.yaml").read_text()
    p = [float(v) for v in re.search(r"projection_matrix:.*?data: \[(.*?)\]", text, re.S)
         .group(1).split(",")]
    # ROS: P = [fx' 0 cx' Tx; ...] with Tx = -fx' B for the right camera.
    assert rig.baseline_m == pytest.approx(-p[3] / p[0], rel=1e-9)


def test_middlebury_calib_txt(data_dir):
    calib = data_dir / "middlebury" / "2014-Q" / "Motorcycle" / "calib.txt"
    rig = surfgrasp.Rig.load(calib)
    mm = float(re.search(r"baseline=\s*([0-9.]+)", calib.read_text()).group(1))
    assert rig.baseline_m == pytest.approx(mm / 1000, rel=1e-9)
    assert not rig.has_robot
