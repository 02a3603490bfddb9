"""The native API: keypoints as a structured array, arrays as OpenCV hands them over, the
thread pool and the GIL."""

import os
import threading
import time

import numpy as np
import pytest

import surfgrasp

cv2 = pytest.importorskip("cv2")


@pytest.fixture(scope="module")
def scene(data_dir):
    return cv2.imread(str(data_dir / "opencv-box" / "box_in_scene.png"), cv2.IMREAD_GRAYSCALE)


def test_keypoints_are_a_structured_array_with_unit_descriptors(scene):
    kps, desc = surfgrasp.detect(scene, threshold=1000)
    assert kps.dtype == surfgrasp.KEYPOINT_DTYPE
    assert len(kps) > 200 and desc.shape == (len(kps), 64) and desc.dtype == np.float32
    assert np.all(np.diff(kps["response"]) <= 0), "strongest first"
    assert set(np.unique(kps["laplacian_sign"])) <= {-1, 1}
    assert kps["x"].min() >= 0 and kps["x"].max() <= scene.shape[1] - 1
    np.testing.assert_allclose(np.linalg.norm(desc, axis=1), 1.0, atol=1e-4)
    few, _ = surfgrasp.detect(scene, threshold=1000, max_keypoints=10)
    np.testing.assert_array_equal(few, kps[:10])


def test_same_output_at_any_thread_count(scene):
    ref = surfgrasp.detect(scene, threshold=400, threads=1)
    for n in (2, 3, 4):
        kps, desc = surfgrasp.detect(scene, threshold=400, threads=n)
        np.testing.assert_array_equal(kps, ref[0])
        np.testing.assert_array_equal(desc, ref[1])


def _threads_now():
    with open("/proc/self/status") as f:
        return next(int(line.split()[1]) for line in f if line.startswith("Threads:"))


@pytest.mark.skipif(not os.path.exists("/proc/self/status"), reason="counts threads in /proc")
def test_asking_for_every_thread_count_in_turn_keeps_few_threads_alive():
    """Each thread count starts a pool of its own; only the sizes used last are kept, so a
    program trying every count from 1 to 40 (820 worker threads in all) ends with at most the
    last four pools' threads (154), and gets the same keypoints at every count."""
    img = np.random.default_rng(3).integers(0, 255, (64, 64), dtype=np.uint8)
    ref = surfgrasp.detect(img, threshold=100, threads=1)
    before = _threads_now()
    for n in range(1, 41):
        kps, _ = surfgrasp.detect(img, threshold=100, threads=n)
        np.testing.assert_array_equal(kps, ref[0])
    last_four = 37 + 38 + 39 + 40
    # Rayon's workers leave shortly after their pool is dropped.
    for _ in range(100):
        if _threads_now() - before <= last_four:
            break
        time.sleep(0.05)
    assert _threads_now() - before <= last_four


def test_strided_views_give_the_output_of_their_contiguous_copies(scene):
    for view in (scene[::2, ::2], scene[10:300, 20:400], scene[:, ::-1], scene.T):
        assert not view.flags["C_CONTIGUOUS"] or view.base is not None
        a = surfgrasp.detect(view, threshold=1000)
        b = surfgrasp.detect(np.ascontiguousarray(view), threshold=1000)
        np.testing.assert_array_equal(a[0], b[0])
        np.testing.assert_array_equal(a[1], b[1])


def test_bgr_is_converted_as_opencv_converts_it(data_dir):
    bgr = cv2.imread(str(data_dir / "oxford" / "graf" / "img1.png"), cv2.IMREAD_COLOR)
    assert bgr.ndim == 3 and bgr.shape[2] == 3
    grey = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
    np.testing.assert_array_equal(surfgrasp.to_gray(bgr), grey)
    np.testing.assert_array_equal(surfgrasp.to_gray(bgr[::3, ::2]), grey[::3, ::2])
    np.testing.assert_array_equal(surfgrasp.to_gray(cv2.cvtColor(bgr, cv2.COLOR_BGR2BGRA)), grey)
    rng = np.random.default_rng(4)
    deep = rng.integers(0, 65536, size=(97, 131, 3), dtype=np.uint16)
    np.testing.assert_array_equal(surfgrasp.to_gray(deep), cv2.cvtColor(deep, cv2.COLOR_BGR2GRAY))
    for colour in (bgr, cv2.cvtColor(bgr, cv2.COLOR_BGR2BGRA)):
        a = surfgrasp.detect(colour, threshold=1000)
        b = surfgrasp.detect(grey, threshold=1000)
        np.testing.assert_array_equal(a[0], b[0])
    one = surfgrasp.detect(grey[:, :, None], threshold=1000)
    np.testing.assert_array_equal(one[0], surfgrasp.detect(grey, threshold=1000)[0])


def test_sixteen_bit_images_scale_to_eight_bit_ones(scene):
    a, _ = surfgrasp.detect(scene, threshold=1000)
    b, _ = surfgrasp.detect(scene.astype(np.uint16) * 257, threshold=1000)
    assert len(a) == len(b)
    np.testing.assert_allclose(b["x"], a["x"], atol=1e-3)
    np.testing.assert_allclose(b["response"], a["response"], rtol=1e-4)


def test_mask_keeps_points_only_where_it_is_set(scene):
    mask = np.zeros_like(scene)
    mask[100:250, 150:350] = 255
    kps, desc = surfgrasp.detect(scene, threshold=400, mask=mask)
    assert len(kps) > 20 and len(desc) == len(kps)
    xs, ys = np.round(kps["x"]).astype(int), np.round(kps["y"]).astype(int)
    assert np.all(mask[ys, xs] != 0)
    everywhere, _ = surfgrasp.detect(scene, threshold=400)
    assert len(everywhere) > len(kps)


def test_the_gil_is_released_while_features_are_computed(scene):
    """A second Python thread runs while detect works: were the GIL held, it could not
    advance during the call (a C extension holding the GIL is never interrupted)."""
    big = cv2.resize(scene, None, fx=4, fy=4, interpolation=cv2.INTER_LINEAR)
    count, running = [0], [True]

    def spin():
        while running[0]:
            count[0] += 1

    t = threading.Thread(target=spin)
    t.start()
    try:
        before = count[0]
        surfgrasp.detect(big, threshold=100, threads=1)
        during = count[0] - before
    finally:
        running[0] = False
        t.join()
    assert during > 10000, during


def test_four_python_threads_at_once_give_the_sequential_results(data_dir):
    d = data_dir / "oxford"
    imgs = [cv2.imread(str(d / s / "img1.png"), cv2.IMREAD_GRAYSCALE)
            for s in ("graf", "boat", "bikes", "leuven")]
    ref = [surfgrasp.detect(i, threshold=1000) for i in imgs]
    out = [None] * 4

    def work(k):
        out[k] = surfgrasp.detect(imgs[k], threshold=1000, threads=1)

    ts = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    for (a, da), (b, db) in zip(out, ref):
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(da, db)


def test_a_fortran_ordered_mask_is_read_in_rows(scene):
    mask = np.zeros_like(scene)
    mask[50:150, 100:400] = 1
    a, _ = surfgrasp.detect(scene, threshold=400, mask=np.asfortranarray(mask))
    b, _ = surfgrasp.detect(scene, threshold=400, mask=mask)
    np.testing.assert_array_equal(a, b)
