"""SURF with OpenCV's interface: ``SURF_create`` and the object it returns.

Code written for ``cv2.xfeatures2d.SURF_create`` runs unchanged on ``surfgrasp.SURF_create``.
Keypoints are real ``cv2.KeyPoint`` objects when OpenCV is importable (so ``cv2.drawKeypoints``,
``cv2.BFMatcher`` and ``cv2.findHomography`` take them as they are), and ``surfgrasp.KeyPoint``
objects with the same attributes otherwise.

OpenCV's conventions, as its SURF sets them:

* ``pt``: the sub-pixel position, pixel centres at integers.
* ``size``: the box filter's side ``L = 7.5 s`` for the SURF scale ``s`` (``s = 1.2 L / 9``).
* ``angle``: degrees in ``[0, 360)`` from +x towards +y (clockwise on screen: OpenCV's SURF
  takes ``atan2`` of its Haar responses with y pointing down); 270 for upright points, as
  OpenCV gives them.
* ``response``: the Hessian determinant at the point, on OpenCV's scale.
* ``octave``: the octave the point was found in, from 0.
* ``class_id``: the sign of the Laplacian, -1 for a bright blob on a dark background, +1 for a
  dark one (OpenCV's SURF stores it there; points of opposite sign never match).

``hessianThreshold`` and ``nOctaveLayers`` mean what they mean in OpenCV: the detector runs
with OpenCV's determinant and octaves (see :func:`detector_settings` for how close the counts
come).
"""

from __future__ import annotations

import math
from typing import Any, List, Optional, Sequence, Tuple

import numpy as np

from . import _native

try:  # OpenCV is optional: with it, keypoints are cv2.KeyPoint objects.
    import cv2 as _cv2  # type: ignore
except ImportError:  # pragma: no cover - exercised in environments without OpenCV
    _cv2 = None

def detector_settings(nOctaveLayers: int, hessianThreshold: float) -> Tuple[int, float]:
    """surfgrasp's filter sizes per octave and determinant threshold for OpenCV's settings.

    ``SURF_create`` runs surfgrasp's detector in OpenCV's convention (``convention="opencv"``:
    OpenCV's box lobes rounded to whole pixels, its weighting of the mixed derivative and its
    doubling octaves, 9, 15, 21, 27, 33 / 21, 33, ... with each size of octave 1 and up made
    odd), in which ``hessianThreshold`` is OpenCV's determinant and ``nOctaveLayers + 2`` the
    filter sizes per octave, as in OpenCV. Counts are 0.90-0.98 times OpenCV's on natural
    images at thresholds 100-2500 (docs/python.md).
    """
    return nOctaveLayers + 2, float(hessianThreshold)


_UPRIGHT_ANGLE = 270.0  # OpenCV's SURF reports upright points at 270 degrees


class KeyPoint:
    """A keypoint with ``cv2.KeyPoint``'s attributes, used where OpenCV is not importable."""

    __slots__ = ("pt", "size", "angle", "response", "octave", "class_id")

    def __init__(self, x: float = 0.0, y: float = 0.0, size: float = 0.0, angle: float = -1.0,
                 response: float = 0.0, octave: int = 0, class_id: int = -1) -> None:
        self.pt = (float(x), float(y))
        self.size = float(size)
        self.angle = float(angle)
        self.response = float(response)
        self.octave = int(octave)
        self.class_id = int(class_id)

    def __repr__(self) -> str:
        return ("KeyPoint(pt=(%.2f, %.2f), size=%.2f, angle=%.2f, response=%.1f, octave=%d, "
                "class_id=%d)" % (self.pt + (self.size, self.angle, self.response, self.octave,
                                            self.class_id)))


def _to_keypoints(rows: np.ndarray, upright: bool) -> List[Any]:
    """Native keypoint rows (x, y, scale, orientation, response, sign, octave) as keypoints,
    the conversions done on whole columns (the constructor calls are most of the cost)."""
    x, y, s, o, r, sign, octave = rows.T
    angle = (np.full(len(rows), _UPRIGHT_ANGLE) if upright
             else np.mod(np.degrees(o), 360.0))
    make = _cv2.KeyPoint if _cv2 is not None else KeyPoint
    return list(map(make, x.tolist(), y.tolist(), (7.5 * s).tolist(), angle.tolist(),
                    r.tolist(), octave.astype(int).tolist(), sign.astype(int).tolist()))


def _from_keypoints(keypoints: Sequence[Any]) -> np.ndarray:
    """Keypoints (cv2.KeyPoint or KeyPoint) as native rows. ``class_id`` carries the Laplacian
    sign (negative: -1, otherwise +1), as on OpenCV's SURF keypoints; keypoints of another
    detector (class_id -1) are described as sign -1, which only matters to matching."""
    rows = np.empty((len(keypoints), 7), dtype=np.float64)
    for i, k in enumerate(keypoints):
        x, y = k.pt
        angle = k.angle if k.angle >= 0 else 0.0
        rows[i] = (x, y, k.size / 7.5, math.radians(angle % 360.0), k.response,
                   -1.0 if k.class_id < 0 else 1.0, max(int(k.octave), 0) & 0xFF)
    return rows


def _descriptors_or_none(desc: np.ndarray) -> Optional[np.ndarray]:
    # OpenCV returns None, not an empty array, when there are no keypoints.
    return desc if len(desc) else None


class SURF:
    """Speeded-Up Robust Features (Bay et al., CVIU 2008) with OpenCV's interface.

    Made by :func:`SURF_create`. Detection and description release the GIL and run on
    ``threads`` worker threads (all cores by default); results are the same at any count.
    """

    def __init__(self, hessianThreshold: float = 100, nOctaves: int = 4,
                 nOctaveLayers: int = 3, extended: bool = False, upright: bool = False,
                 threads: Optional[int] = None) -> None:
        self.setHessianThreshold(hessianThreshold)
        self.setNOctaves(nOctaves)
        self.setNOctaveLayers(nOctaveLayers)
        self.setExtended(extended)
        self.setUpright(upright)
        self._threads = threads

    # --- OpenCV's Feature2D interface -------------------------------------------------
    def detect(self, image: np.ndarray, mask: Optional[np.ndarray] = None) -> Tuple[Any, ...]:
        """Detects keypoints in ``image`` (2-D uint8/uint16, or BGR/BGRA), strongest first."""
        rows, _ = self._native(image, mask, describe=False)
        return tuple(_to_keypoints(rows, self._upright))

    def compute(self, image: np.ndarray, keypoints: Sequence[Any],
                descriptors: Optional[np.ndarray] = None) -> Tuple[Tuple[Any, ...], Optional[np.ndarray]]:
        """Describes ``image`` at ``keypoints``: their orientations are assigned anew (unless
        upright), as OpenCV's SURF does. Returns ``(keypoints, descriptors)``."""
        if len(keypoints) == 0:
            return (), None
        rows, desc = _native.describe(image, _from_keypoints(keypoints), self._upright,
                                      self._extended, self._threads)
        return tuple(_to_keypoints(rows, self._upright)), _descriptors_or_none(desc)

    def detectAndCompute(self, image: np.ndarray, mask: Optional[np.ndarray],
                         descriptors: Optional[np.ndarray] = None,
                         useProvidedKeypoints: bool = False,
                         keypoints: Optional[Sequence[Any]] = None):
        """Detects and describes in one pass; returns ``(keypoints, descriptors)``, the
        descriptors float32 of shape (N, 64) or (N, 128). With ``useProvidedKeypoints``,
        describes the given ``keypoints`` instead (as :meth:`compute`)."""
        if useProvidedKeypoints:
            return self.compute(image, keypoints or ())
        rows, desc = self._native(image, mask, describe=True)
        return tuple(_to_keypoints(rows, self._upright)), _descriptors_or_none(desc)

    def _native(self, image, mask, describe):
        layers, threshold = detector_settings(self._layers, self._hessian)
        return _native.detect(image, threshold, self._octaves, layers, self._upright,
                              self._extended, None, mask, self._threads, describe, "opencv")

    def descriptorSize(self) -> int:
        """64, or 128 when extended."""
        return 128 if self._extended else 64

    def descriptorType(self) -> int:
        """``cv2.CV_32F`` (5)."""
        return 5

    def defaultNorm(self) -> int:
        """``cv2.NORM_L2`` (4)."""
        return 4

    def empty(self) -> bool:
        return False

    def getDefaultName(self) -> str:
        return "Feature2D.SURF"

    # --- getters and setters, as OpenCV's ---------------------------------------------
    def setHessianThreshold(self, hessianThreshold: float) -> None:
        t = float(hessianThreshold)
        if not (math.isfinite(t) and t >= 0):
            raise ValueError("hessianThreshold must be a finite number >= 0, got %r"
                             % (hessianThreshold,))
        self._hessian = t

    def getHessianThreshold(self) -> float:
        return self._hessian

    def setNOctaves(self, nOctaves: int) -> None:
        n = int(nOctaves)
        if not 1 <= n <= 8:
            raise ValueError("nOctaves must be between 1 and 8, got %r" % (nOctaves,))
        self._octaves = n

    def getNOctaves(self) -> int:
        return self._octaves

    def setNOctaveLayers(self, nOctaveLayers: int) -> None:
        n = int(nOctaveLayers)
        if not 1 <= n <= 8:
            raise ValueError("nOctaveLayers must be between 1 and 8, got %r" % (nOctaveLayers,))
        self._layers = n

    def getNOctaveLayers(self) -> int:
        return self._layers

    def setExtended(self, extended: bool) -> None:
        self._extended = bool(extended)

    def getExtended(self) -> bool:
        return self._extended

    def setUpright(self, upright: bool) -> None:
        self._upright = bool(upright)

    def getUpright(self) -> bool:
        return self._upright

    def __repr__(self) -> str:
        return ("<surfgrasp SURF hessianThreshold=%g nOctaves=%d nOctaveLayers=%d extended=%s "
                "upright=%s>" % (self._hessian, self._octaves, self._layers, self._extended,
                                 self._upright))


def SURF_create(hessianThreshold: float = 100, nOctaves: int = 4, nOctaveLayers: int = 3,
                extended: bool = False, upright: bool = False) -> SURF:
    """SURF_create([, hessianThreshold[, nOctaves[, nOctaveLayers[, extended[, upright]]]]]) -> retval

    .  @param hessianThreshold Threshold for the Hessian keypoint detector used in SURF, on
    .  OpenCV's determinant.
    .  @param nOctaves Number of pyramid octaves the keypoint detector will use.
    .  @param nOctaveLayers Number of octave layers within each octave.
    .  @param extended Extended descriptor flag (true - use extended 128-element descriptors;
    .  false - use 64-element descriptors).
    .  @param upright Up-right or rotated features flag (true - do not compute orientation of
    .  features; false - compute orientation).

    A drop-in for ``cv2.xfeatures2d.SURF_create``: the same arguments, methods
    (``detect``, ``compute``, ``detectAndCompute``, ``descriptorSize``, ``descriptorType``,
    ``defaultNorm``, the getters and setters) and keypoint conventions, without building
    OpenCV's non-free module.
    """
    return SURF(hessianThreshold, nOctaves, nOctaveLayers, extended, upright)
