"""Bad input gives a Python exception naming the argument, file or key, never a crash."""

import numpy as np
import pytest

import surfgrasp


@pytest.mark.parametrize("image, error, words", [
    (np.zeros((0, 0), np.uint8), ValueError, "empty"),
    (np.zeros((1, 1), np.uint8), ValueError, "smaller than"),
    (np.zeros((5, 200), np.uint8), ValueError, "smaller than"),
    (np.full((64, 64), np.nan, np.float32), TypeError, "float32"),
    (np.zeros((64, 64), np.float64), TypeError, "float64"),
    (np.zeros((64, 64), bool), TypeError, "bool"),
    (np.zeros((64, 64), np.int32), TypeError, "int32"),
    (np.zeros((64, 64, 5), np.uint8), ValueError, "shape"),
    (np.zeros((64, 64, 3, 2), np.uint8), ValueError, "shape"),
    (np.zeros(64, np.uint8), ValueError, "shape"),
    ([[0] * 64] * 64, TypeError, "NumPy array"),
    (None, TypeError, "NumPy array"),
])
def test_bad_images_raise(image, error, words):
    with pytest.raises(error, match=words):
        surfgrasp.detect(image)
    with pytest.raises(error, match=words):
        surfgrasp.SURF_create().detectAndCompute(image, None)


def test_bad_settings_raise():
    img = (np.random.default_rng(1).random((80, 80)) * 255).astype(np.uint8)
    with pytest.raises(ValueError, match="threshold"):
        surfgrasp.detect(img, threshold=-1)
    with pytest.raises(ValueError, match="threads"):
        surfgrasp.detect(img, threads=0)
    with pytest.raises(ValueError, match="layers"):
        surfgrasp.detect(img, layers=2)
    with pytest.raises(ValueError, match="mask"):
        surfgrasp.detect(img, mask=np.ones((10, 10), np.uint8))
    with pytest.raises(TypeError, match="mask"):
        surfgrasp.detect(img, mask=np.ones((80, 80), np.float32))
    with pytest.raises(ValueError, match="nOctaves"):
        surfgrasp.SURF_create(nOctaves=0)


def test_bad_keypoints_for_compute_raise():
    img = (np.random.default_rng(2).random((80, 80)) * 255).astype(np.uint8)
    kp = surfgrasp.KeyPoint(40, 40, float("inf"))
    with pytest.raises(ValueError, match="keypoints\\[0\\]"):
        surfgrasp.SURF().compute(img, [kp])


def test_a_garbage_model_file_names_the_file(tmp_path):
    p = tmp_path / "garbage.model"
    p.write_bytes(b"surfgrasp-model 1\n{not json")
    with pytest.raises(surfgrasp.FileError, match="garbage.model"):
        surfgrasp.Model.load(p)
    q = tmp_path / "noise.png"
    q.write_bytes(np.random.default_rng(3).bytes(5000))
    with pytest.raises(surfgrasp.FileError, match="noise.png"):
        surfgrasp.Model.load(q)
    assert issubclass(surfgrasp.FileError, surfgrasp.Error)


def test_rig_files_missing_or_wrong_name_the_file_and_key(tmp_path):
    with pytest.raises(surfgrasp.FileError, match="nowhere.yaml"):
        surfgrasp.Rig.load(tmp_path / "nowhere.yaml")
    bad = tmp_path / "rig.yaml"
    bad.write_text("left:\n  fx: -5\n")
    with pytest.raises(surfgrasp.Error, match="rig.yaml"):
        surfgrasp.Rig.load(bad)
    with pytest.raises(TypeError):
        surfgrasp.Rig.load()


def test_a_featureless_target_is_refused():
    with pytest.raises(ValueError, match="no features"):
        surfgrasp.Model.build(np.full((100, 100), 7, np.uint8))


def test_an_array_above_the_size_limit_is_refused_before_any_work():
    img = np.zeros((400, 300), np.uint8)
    surfgrasp.set_max_image_mpx(0.1)
    try:
        with pytest.raises(ValueError, match="0.1 Mpx.*set_max_image_mpx"):
            surfgrasp.detect(img)
        with pytest.raises(ValueError, match="limit"):
            surfgrasp.SURF_create().detect(img[:, :, None].repeat(3, axis=2))
    finally:
        surfgrasp.set_max_image_mpx(64)
    assert len(surfgrasp.detect(img)[0]) == 0
    with pytest.raises(ValueError, match="positive"):
        surfgrasp.set_max_image_mpx(0)
