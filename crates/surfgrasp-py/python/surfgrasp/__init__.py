"""surfgrasp: SURF features, and a known textured object's position and pose from a stereo pair.

Two ways in:

* ``surfgrasp.SURF_create(...)``: a drop-in for OpenCV's ``cv2.xfeatures2d.SURF_create``
  (which no OpenCV wheel ships), with OpenCV's keypoints and conventions.
* The native API: :func:`detect` (keypoints as a NumPy structured array), :class:`Model`,
  :class:`Rig` and :class:`Locator`, whose ``locate(left, right)`` gives the target's position
  in the camera and robot frames, its 6-DoF pose and grasp points, or "not found" with the
  reason. ``result.to_dict()`` is exactly ``surfgrasp locate --json``.

Images are NumPy arrays as OpenCV hands them over: 2-D uint8 or uint16, or 3-channel BGR
(converted as ``cv2.cvtColor(..., cv2.COLOR_BGR2GRAY)`` does), any strides. Units are metres
and radians; camera frames are optical (x right, y down, z forward).
"""

from __future__ import annotations

import json
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from . import _native
from ._cv import SURF, KeyPoint, SURF_create, detector_settings
from ._native import (CalibrationError, Error, FileError, Model, Rig, set_max_image_mpx,
                      to_gray)

__all__ = [
    "SURF_create", "SURF", "KeyPoint", "detector_settings", "KEYPOINT_DTYPE",
    "detect",
    "Model", "Rig", "Locator", "Stream", "LocateResult", "Pose", "Error", "FileError",
    "CalibrationError", "set_max_image_mpx", "to_gray",
]
__version__ = "0.1.0"

#: The fields of :func:`detect`'s keypoints: position (px, pixel centres at integers), SURF
#: scale ``s`` (px), orientation (radians from +x towards +y, 0 when upright), the Hessian
#: determinant, the Laplacian's sign (-1 bright blob, +1 dark blob) and the octave.
KEYPOINT_DTYPE = np.dtype([
    ("x", np.float32), ("y", np.float32), ("scale", np.float32), ("orientation", np.float32),
    ("response", np.float32), ("laplacian_sign", np.int8), ("octave", np.uint8),
])


def detect(image: np.ndarray, threshold: float = 100.0, upright: bool = False,
           extended: bool = False, max_keypoints: Optional[int] = None,
           mask: Optional[np.ndarray] = None, octaves: int = 4, layers: int = 4,
           threads: Optional[int] = None) -> Tuple[np.ndarray, np.ndarray]:
    """SURF keypoints and descriptors of ``image``, strongest first.

    ``threshold`` is surfgrasp's own determinant threshold with Bay's weighting of the mixed
    derivative (the CLI's ``--threshold``; ``SURF_create`` converts OpenCV's settings, see
    :func:`detector_settings`); ``layers`` is filter sizes per octave. Returns ``(keypoints, descriptors)``: a structured array
    of :data:`KEYPOINT_DTYPE` and float32 descriptors of shape (N, 64), or (N, 128) when
    ``extended``. The same input gives the same output at any ``threads``.
    """
    if max_keypoints is not None and int(max_keypoints) < 0:
        raise ValueError("max_keypoints must be >= 0, got %r" % (max_keypoints,))
    rows, desc = _native.detect(image, float(threshold), int(octaves), int(layers),
                                bool(upright), bool(extended),
                                None if max_keypoints is None else int(max_keypoints), mask,
                                threads, True)
    kps = np.empty(len(rows), dtype=KEYPOINT_DTYPE)
    for i, name in enumerate(KEYPOINT_DTYPE.names):
        kps[name] = rows[:, i]
    return kps, desc


class Pose:
    """A rigid pose: ``position`` (metres, shape (3,)), ``quaternion`` (x, y, z, w) and the
    4x4 homogeneous ``matrix`` taking points of the target's frame to the frame the pose is
    given in (``X = M X_target``). The target frame: origin at the face's centre, x along the
    target image's columns, y along its rows, z = x cross y, into the face."""

    __slots__ = ("position", "quaternion")

    def __init__(self, position: Sequence[float], quaternion_xyzw: Sequence[float]) -> None:
        self.position = np.asarray(position, dtype=np.float64)
        self.quaternion = np.asarray(quaternion_xyzw, dtype=np.float64)

    @property
    def matrix(self) -> np.ndarray:
        x, y, z, w = self.quaternion / np.linalg.norm(self.quaternion)
        m = np.eye(4)
        m[:3, :3] = [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
        m[:3, 3] = self.position
        return m

    def __repr__(self) -> str:
        return "Pose(position=%s, quaternion_xyzw=%s)" % (np.round(self.position, 5).tolist(),
                                                         np.round(self.quaternion, 5).tolist())


def _array_or_none(v: Optional[Sequence[float]]) -> Optional[np.ndarray]:
    return None if v is None else np.asarray(v, dtype=np.float64)


class LocateResult:
    """One stereo pair's result.

    ``found`` and, when not found, ``reason``; ``camera_xyz_m`` and ``robot_xyz_m`` (the face
    centre, shape (3,), or None); ``pose`` (camera frame) and ``robot_pose`` (:class:`Pose` or
    None); ``grasp`` (a dict, with a box depth); ``tracked`` (a :class:`Stream`'s pair found
    where the pair before predicted it); ``to_dict()``: the ``locate --json`` object.
    """

    def __init__(self, report: Dict[str, Any]) -> None:
        self._report = report
        self.found: bool = report["found"]
        self.reason: Optional[str] = report["reason"]
        self.camera_xyz_m = _array_or_none(report["camera_xyz_m"])
        self.robot_xyz_m = _array_or_none(report["robot_xyz_m"])
        pose = report.get("pose")
        self.pose = None if pose is None else Pose(pose["camera"]["position_m"],
                                                   pose["camera"]["quaternion_xyzw"])
        robot = pose and pose.get("robot")
        self.robot_pose = None if not robot else Pose(robot["position_m"],
                                                      robot["quaternion_xyzw"])
        self.grasp: Optional[Dict[str, Any]] = report.get("grasp")
        self.tracked: bool = bool(report.get("tracked", False))
        #: Every located instance of every target (dicts as ``locate --json``'s ``objects``:
        #: ``target``, ``instance``, ``camera_xyz_m``, ``robot_xyz_m``, ``pose``, ...).
        self.objects: List[Dict[str, Any]] = report.get("objects", [])

    def to_dict(self) -> Dict[str, Any]:
        """The result as ``surfgrasp locate --json`` prints it."""
        return json.loads(json.dumps(self._report))

    def __bool__(self) -> bool:
        return self.found

    def __repr__(self) -> str:
        if not self.found:
            return "LocateResult(found=False, reason=%r)" % (self.reason,)
        return "LocateResult(found=True, camera_xyz_m=%s, robot_xyz_m=%s)" % (
            np.round(self.camera_xyz_m, 5).tolist(),
            None if self.robot_xyz_m is None else np.round(self.robot_xyz_m, 5).tolist())


class Locator:
    """Locates a target in stereo pairs: built once (model, rig, settings), called per pair.

    ``Locator(models, rig, robot=None, **options)``: ``models`` a :class:`Model` or a list of
    them (every target is searched in the same features, each named by its model's ``name``,
    which must differ; the first is the one the result's single-target fields report);
    ``rig`` a :class:`Rig`; ``robot`` a robot file's path or a 4x4 matrix (the left camera's
    pose in the robot frame; default: the rig's). Options, as ``locate``'s flags: ``method``
    ("default" or "paper"), ``centre`` ("local", "homography" or "keypoints"), ``max_epipolar_px``,
    ``upsampled_retry``, ``min_inliers``, ``ratio``, ``box_depth`` (metres: adds grasp
    points; needs the model's size), ``max_instances`` (per target, default 8), ``threads``.
    """

    def __init__(self, models: Union[Model, Sequence[Model]], rig: Rig,
                 robot: Union[None, str, "np.ndarray"] = None, **options: Any) -> None:
        if isinstance(models, Model):
            models = [models]
        models = list(models)
        if not models:
            raise ValueError("Locator needs at least one target model")
        if robot is not None and not isinstance(robot, np.ndarray):
            robot = str(robot)
        self._native = _native.Locator(models, rig, robot, **options)

    def locate(self, left: np.ndarray, right: np.ndarray) -> LocateResult:
        """Locates the target in the rectified or raw stereo pair ``left``, ``right`` (arrays
        as :func:`detect` takes, of the sizes the rig was calibrated for)."""
        return LocateResult(json.loads(self._native.locate_json(left, right)))

    def stream(self) -> "Stream":
        """A :class:`Stream` of pairs for this locator: a camera loop's, tracked from pair to
        pair. Each stream keeps its own memory; the locator itself stays stateless."""
        return Stream(self._native.stream())


class Stream:
    """Consecutive stereo pairs of one camera, handed over one at a time (``Locator.stream()``).

    ``locate(left, right)`` locates the target as ``Locator.locate`` does, but first where the
    pair before predicts it, only in windows there: several times faster while that holds, and
    with every check of a full detection (which runs in the same call when it does not hold).
    ``result.tracked`` says which. The results are those of ``surfgrasp locate --pairs`` on the
    same images. An error raises; an array that cannot be read leaves the stream as it was,
    and a pair that cannot be located (one of another size than the stream's, say) counts as
    a frame that passed. Calls on one stream from several threads take turns.

    ``stamp`` is when the pair was taken, in seconds on a clock that does not go back (the
    camera's time stamp). With stamps the prediction moves the target by the time that passed,
    so a loop that drops frames while it works keeps tracking; without, by one frame per call.
    Once the target moves by the second, a pair without a later stamp is searched in full.
    """

    def __init__(self, native: Any) -> None:
        self._native = native

    def locate(self, left: np.ndarray, right: np.ndarray,
               stamp: Optional[float] = None) -> LocateResult:
        """Locates the target in the stream's next pair ``left``, ``right``, taken at
        ``stamp`` seconds when given (a stamp that is not finite raises ``ValueError``)."""
        return LocateResult(json.loads(self._native.locate_json(left, right, stamp)))

    def skip(self) -> None:
        """Takes note of a pair that never reached ``locate`` (a frame the camera dropped, an
        image that could not be decoded): without stamps, the next call's prediction then
        covers two frames, as it would had the pair been located."""
        self._native.skip()
