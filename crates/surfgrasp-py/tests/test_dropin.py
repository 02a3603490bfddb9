"""SURF_create as a drop-in for OpenCV's: our keypoints through OpenCV's own matcher and
homography estimator, scored against ground truth and against OpenCV's SIFT."""

import numpy as np
import pytest

import surfgrasp

cv2 = pytest.importorskip("cv2")


def _homography(kp1, d1, kp2, d2, ratio=0.75):
    """Lowe's ratio test with cv2.BFMatcher, then cv2.findHomography with RANSAC."""
    pairs = cv2.BFMatcher(cv2.NORM_L2).knnMatch(d1, d2, k=2)
    good = [m for m, n in (p for p in pairs if len(p) == 2) if m.distance < ratio * n.distance]
    src = np.float32([kp1[m.queryIdx].pt for m in good])
    dst = np.float32([kp2[m.trainIdx].pt for m in good])
    h, inliers = cv2.findHomography(src, dst, cv2.RANSAC, 3.0)
    return h, int(inliers.sum()), len(good)


def _map(h, pts):
    p = np.c_[pts, np.ones(len(pts))] @ h.T
    return p[:, :2] / p[:, 2:]


def _grid(w, h, margin=0.1, n=10):
    xs = np.linspace(margin * w, (1 - margin) * w, n)
    ys = np.linspace(margin * h, (1 - margin) * h, n)
    return np.array([(x, y) for y in ys for x in xs])


@pytest.mark.parametrize("seq", ["graf", "boat", "bikes", "leuven"])
def test_oxford_homography_from_our_keypoints_matches_the_ground_truth(data_dir, seq):
    d = data_dir / "oxford" / seq
    a = cv2.imread(str(d / "img1.png"), cv2.IMREAD_GRAYSCALE)
    b = cv2.imread(str(d / "img2.png"), cv2.IMREAD_GRAYSCALE)
    truth = np.loadtxt(str(d / "H1to2p"))
    surf = surfgrasp.SURF_create(400)
    kp1, d1 = surf.detectAndCompute(a, None)
    kp2, d2 = surf.detectAndCompute(b, None)
    h, inliers, _ = _homography(kp1, d1, kp2, d2)
    grid = _grid(a.shape[1], a.shape[0])
    err = np.linalg.norm(_map(h, grid) - _map(truth, grid), axis=1)
    assert inliers >= 50, inliers
    assert err.mean() < 1.5, (seq, err.mean())


def test_box_found_in_the_scene_where_opencv_sift_finds_it(data_dir):
    box = cv2.imread(str(data_dir / "opencv-box" / "box.png"), cv2.IMREAD_GRAYSCALE)
    scene = cv2.imread(str(data_dir / "opencv-box" / "box_in_scene.png"), cv2.IMREAD_GRAYSCALE)
    surf = surfgrasp.SURF_create(400)
    kp1, d1 = surf.detectAndCompute(box, None)
    kp2, d2 = surf.detectAndCompute(scene, None)
    ours, inliers, _ = _homography(kp1, d1, kp2, d2)
    sift = cv2.SIFT_create()
    s1, e1 = sift.detectAndCompute(box, None)
    s2, e2 = sift.detectAndCompute(scene, None)
    theirs, _, _ = _homography(s1, e1, s2, e2)
    h, w = box.shape
    corners = np.array([(0, 0), (w - 1, 0), (w - 1, h - 1), (0, h - 1)], dtype=float)
    gap = np.linalg.norm(_map(ours, corners) - _map(theirs, corners), axis=1)
    assert inliers >= 30, inliers
    # Two independent estimates, each off by a few pixels at the corners (extrapolated from
    # the inliers inside): within 2 % of the box's diagonal of each other.
    assert gap.max() < 0.02 * np.hypot(w, h), gap


def test_keypoints_are_opencv_keypoints_that_opencv_draws(data_dir):
    img = cv2.imread(str(data_dir / "opencv-box" / "box.png"), cv2.IMREAD_GRAYSCALE)
    kps = surfgrasp.SURF_create(400).detect(img)
    assert len(kps) > 100 and all(isinstance(k, cv2.KeyPoint) for k in kps)
    drawn = cv2.drawKeypoints(img, kps, None, flags=cv2.DRAW_MATCHES_FLAGS_DRAW_RICH_KEYPOINTS)
    assert drawn.shape == img.shape + (3,)
    # Rich drawing paints circles of the keypoints' sizes: colour appears where grey was.
    assert (drawn[..., 0] != drawn[..., 1]).sum() > 1000


def test_interface_matches_opencvs():
    s = surfgrasp.SURF_create()
    assert (s.getHessianThreshold(), s.getNOctaves(), s.getNOctaveLayers()) == (100, 4, 3)
    assert not s.getExtended() and not s.getUpright()
    assert s.descriptorSize() == 64 and s.descriptorType() == cv2.CV_32F
    assert s.defaultNorm() == cv2.NORM_L2
    s.setExtended(True)
    s.setUpright(True)
    s.setHessianThreshold(300)
    s.setNOctaves(3)
    s.setNOctaveLayers(2)
    assert s.descriptorSize() == 128 and s.getUpright() and s.getHessianThreshold() == 300
    assert (s.getNOctaves(), s.getNOctaveLayers()) == (3, 2)
    with pytest.raises(ValueError):
        s.setHessianThreshold(float("nan"))


def test_upright_extended_descriptors_and_upright_angle(data_dir):
    img = cv2.imread(str(data_dir / "opencv-box" / "box.png"), cv2.IMREAD_GRAYSCALE)
    kps, desc = surfgrasp.SURF_create(400, extended=True, upright=True).detectAndCompute(img, None)
    assert desc.shape == (len(kps), 128) and desc.dtype == np.float32
    assert {k.angle for k in kps} == {270.0}
    np.testing.assert_allclose(np.linalg.norm(desc, axis=1), 1.0, atol=1e-4)


def test_compute_on_provided_keypoints_reproduces_detect_and_compute(data_dir):
    img = cv2.imread(str(data_dir / "opencv-box" / "box.png"), cv2.IMREAD_GRAYSCALE)
    s = surfgrasp.SURF_create(400)
    kps, desc = s.detectAndCompute(img, None)
    again, desc2 = s.compute(img, s.detect(img))
    assert len(again) == len(kps)
    np.testing.assert_allclose([k.angle for k in again], [k.angle for k in kps], atol=1e-3)
    np.testing.assert_allclose(desc2, desc, atol=1e-5)
    same, desc3 = s.detectAndCompute(img, None, useProvidedKeypoints=True, keypoints=kps)
    np.testing.assert_allclose(desc3, desc, atol=1e-5)


def test_rotating_the_image_turns_opencv_angles_as_opencv_defines_them(data_dir):
    """The image turned 90 degrees clockwise (cv2.rotate) turns every angle by +90 degrees, as
    cv2.KeyPoint.angle runs (clockwise on screen); the fixture test below checks the angles
    against OpenCV's own keypoints."""
    img = cv2.imread(str(data_dir / "opencv-box" / "box.png"), cv2.IMREAD_GRAYSCALE)
    turned = cv2.rotate(img, cv2.ROTATE_90_CLOCKWISE)
    s = surfgrasp.SURF_create(1000)
    a, b = s.detect(img), s.detect(turned)
    h = img.shape[0]
    pts_b = np.array([k.pt for k in b])
    diffs = []
    for k in a:
        x, y = k.pt
        # (x, y) -> (h - 1 - y, x) under a clockwise quarter turn
        d = np.linalg.norm(pts_b - (h - 1 - y, x), axis=1)
        j = int(d.argmin())
        if d[j] < 0.3 and abs(b[j].size - k.size) < 0.05 * k.size:
            diffs.append((b[j].angle - k.angle) % 360)
    diffs = np.array(diffs)
    assert len(diffs) > 50
    # A clockwise turn of the picture is a clockwise turn of each keypoint's direction;
    # OpenCV's angles run clockwise on screen (from +x towards +y, y down), so they grow by 90.
    near = np.abs(((diffs - 90) + 180) % 360 - 180) < 5
    assert near.mean() > 0.9, np.round(diffs[:20], 1)


def test_without_opencv_keypoints_carry_the_same_attributes(data_dir, monkeypatch):
    img = cv2.imread(str(data_dir / "opencv-box" / "box.png"), cv2.IMREAD_GRAYSCALE)
    with_cv = surfgrasp.SURF_create(400).detect(img)
    monkeypatch.setattr(surfgrasp._cv, "_cv2", None)
    plain, desc = surfgrasp.SURF_create(400).detectAndCompute(img, None)
    assert all(type(k) is surfgrasp.KeyPoint for k in plain) and len(desc) == len(plain)
    for a, b in zip(with_cv, plain):
        assert a.pt == pytest.approx(b.pt) and a.size == pytest.approx(b.size, rel=1e-6)
        assert a.angle == pytest.approx(b.angle, abs=1e-3)
        assert (a.octave, a.class_id) == (b.octave, b.class_id)
        assert a.response == pytest.approx(b.response, rel=1e-6)
    # compute takes them back
    again, d2 = surfgrasp.SURF_create(400).compute(img, plain)
    np.testing.assert_allclose(d2, desc, atol=1e-5)


FIXTURE = __import__("pathlib").Path(__file__).parent / "fixtures" / "opencv_surf_counts.json"
# The largest count difference from OpenCV's allowed, per nOctaveLayers.
COUNT_TOLERANCE = {3: 0.15, 2: 0.15, 4: 0.15}


def _grey(path):
    im = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    return im if im.ndim == 2 else cv2.cvtColor(im, cv2.COLOR_BGR2GRAY)


def test_hessian_threshold_gives_opencvs_keypoint_counts(data_dir):
    """OpenCV SURF's counts (its non-free build, written once to the fixture) on natural
    images at thresholds 100-2500: ours at the same settings within 15 %."""
    import json
    fx = json.loads(FIXTURE.read_text())
    images, worst = {}, {}
    for c in fx["counts"]:
        img = images.setdefault(c["image"], _grey(data_dir / c["image"]))
        s = surfgrasp.SURF_create(c["hessianThreshold"], 4, c["nOctaveLayers"], False,
                                  c["upright"])
        ratio = len(s.detect(img)) / c["count"]
        key = c["nOctaveLayers"]
        worst[key] = max(worst.get(key, 0.0), abs(ratio - 1))
        assert abs(ratio - 1) <= COUNT_TOLERANCE[key], (c, ratio)
    assert set(worst) == set(COUNT_TOLERANCE), worst


def test_keypoints_agree_with_opencvs_own_where_both_find_a_point(data_dir):
    """OpenCV's strongest SURF keypoints on one image (fixture): where we find a point at the
    same place and size, its angle, Laplacian sign, response and octave are OpenCV's."""
    import json
    fx = json.loads(FIXTURE.read_text())["keypoints"]
    img = _grey(data_dir / fx["image"])
    ours = surfgrasp.SURF_create(fx["hessianThreshold"]).detect(img)
    pts = np.array([k.pt for k in ours])
    sizes = np.array([k.size for k in ours])
    matched, angle_ok, sign_ok, octave_ok, response_ratio = 0, 0, 0, 0, []
    for x, y, size, angle, response, octave, class_id in fx["rows"]:
        d = np.hypot(pts[:, 0] - x, pts[:, 1] - y)
        cand = np.where((d < 1.0) & (np.abs(sizes / size - 1) < 0.25))[0]
        if len(cand) == 0:
            continue
        k = ours[cand[np.argmin(d[cand])]]
        matched += 1
        angle_ok += abs((k.angle - angle + 180) % 360 - 180) < 15
        sign_ok += k.class_id == class_id
        octave_ok += k.octave == octave
        response_ratio.append(k.response / response)
    n = len(fx["rows"])
    assert matched >= 0.6 * n, (matched, n)
    assert sign_ok == matched
    assert angle_ok >= 0.85 * matched, (angle_ok, matched)
    assert octave_ok >= 0.8 * matched, (octave_ok, matched)
    assert 0.8 < np.median(response_ratio) < 1.25, np.median(response_ratio)
