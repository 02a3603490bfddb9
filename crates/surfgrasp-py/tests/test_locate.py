"""The locate pipeline from Python against the command line on the same files, and against
the rendering's ground truth."""

import json
import subprocess
import threading

import numpy as np
import pytest

import surfgrasp
from conftest import run_cli

cv2 = pytest.importorskip("cv2")


@pytest.fixture(scope="module")
def sample(cli, tmp_path_factory):
    """The built-in sample's files, written by `surfgrasp locate --save-sample`."""
    d = tmp_path_factory.mktemp("sample")
    run_cli(cli, "locate", "--save-sample", d)
    return d


def _images(d):
    read = lambda n: cv2.imread(str(d / n), cv2.IMREAD_GRAYSCALE)
    return read("target.png"), read("left.png"), read("right.png")


def _cli_json(cli, d, *extra):
    return json.loads(run_cli(cli, "locate", "--target", d / "target.png", "--left",
                              d / "left.png", "--right", d / "right.png", "--rig",
                              d / "rig.yaml", "--robot", d / "robot.yaml", "--json", *extra))


def _locator(d, size, **options):
    target, _, _ = _images(d)
    model = surfgrasp.Model.build(target, size_m=tuple(size))
    return surfgrasp.Locator(model, surfgrasp.Rig.load(d / "rig.yaml"), robot=d / "robot.yaml",
                             **options)


def test_the_sample_located_from_python_as_the_cli_locates_it(cli, sample):
    truth = json.loads((sample / "truth.json").read_text())
    size = truth["target_size_m"]
    expected = _cli_json(cli, sample, "--target-size", "%gx%g" % tuple(size), "--box-depth",
                         "0.05")
    _, left, right = _images(sample)
    result = _locator(sample, size, box_depth=0.05).locate(left, right)
    assert result.found and expected["found"]
    # The same answer as the CLI on the same files, to 0.1 mm ...
    assert np.linalg.norm(result.camera_xyz_m - expected["camera_xyz_m"]) < 1e-4
    assert np.linalg.norm(result.robot_xyz_m - expected["robot_xyz_m"]) < 1e-4
    # ... and both within a millimetre of the rendering's truth.
    assert np.linalg.norm(result.camera_xyz_m - truth["camera_xyz_m"]) < 1e-3
    assert np.linalg.norm(result.robot_xyz_m - truth["robot_xyz_m"]) < 1e-3
    # to_dict() is the CLI's JSON, but for the inputs' names and the timings.
    got = result.to_dict()
    assert set(got) == set(expected)
    for key in set(expected) - {"timing_ms", "target", "left", "right", "rig", "objects"}:
        assert got[key] == expected[key], key
    # Every instance too, but for the inputs' names: the images' and the target's (the
    # CLI's is its file's stem; an array has none).
    def unnamed(objects):
        out = []
        for o in objects:
            o = {k: v for k, v in o.items() if k != "target"}
            for side in ("left", "right"):
                o[side] = {k: v for k, v in o[side].items() if k != "image"}
            out.append(o)
        return out
    assert len(got["objects"]) == len(expected["objects"]) == 1
    assert unnamed(got["objects"]) == unnamed(expected["objects"])
    assert got["objects"][0]["camera_xyz_m"] == got["camera_xyz_m"]
    for side in ("left", "right"):
        assert set(got[side]) == set(expected[side])
        for key in set(expected[side]) - {"image"}:
            assert got[side][key] == expected[side][key], (side, key)
        assert got[side]["image"]["keypoints"] == expected[side]["image"]["keypoints"]


def test_plain_first_off_is_the_clis_whole_model(cli, sample):
    """`plain_first=False` locates as `locate --no-plain-first` does, and differs from the
    first look's result on the sample (whose face is within its 25 degrees), both within a
    millimetre of the truth."""
    truth = json.loads((sample / "truth.json").read_text())
    _, left, right = _images(sample)
    size = truth["target_size_m"]
    extra = ("--target-size", "%gx%g" % tuple(size))
    whole = _cli_json(cli, sample, "--no-plain-first", *extra)
    first = _cli_json(cli, sample, *extra)
    got = _locator(sample, size, plain_first=False).locate(left, right)
    assert np.linalg.norm(got.camera_xyz_m - whole["camera_xyz_m"]) < 1e-9
    assert got.to_dict()["params"] == whole["params"]
    assert whole["params"]["locate"]["detect"]["plain_first"] is None
    assert first["params"]["locate"]["detect"]["plain_first"]["max_tilt_deg"] == 25.0
    assert whole["left"]["matches"] != first["left"]["matches"]
    # Which features each view was matched against: the whole model's, or on the first look
    # the target image's own, fewer.
    keypoints = whole["target"]["keypoints"]
    assert got.to_dict()["left"]["model_features"] == keypoints
    assert whole["left"]["model_features"] == keypoints
    assert 0 < first["left"]["model_features"] < keypoints
    for r in (whole, first):
        assert np.linalg.norm(np.subtract(r["camera_xyz_m"], truth["camera_xyz_m"])) < 1e-3


def test_the_pose_matrix_agrees_with_its_quaternion_and_the_grasp_is_present(sample):
    truth = json.loads((sample / "truth.json").read_text())
    _, left, right = _images(sample)
    r = _locator(sample, truth["target_size_m"], box_depth=0.05).locate(left, right)
    m = r.pose.matrix
    np.testing.assert_allclose(m[:3, :3] @ m[:3, :3].T, np.eye(3), atol=1e-9)
    assert abs(np.linalg.det(m[:3, :3]) - 1) < 1e-9
    np.testing.assert_allclose(m[:3, 3], r.pose.position)
    # The pose's origin is the face centre; the robot pose is the robot transform of it.
    assert np.linalg.norm(r.pose.position - r.camera_xyz_m) < 2e-3
    assert r.robot_pose is not None and r.grasp is not None
    assert r.grasp["frame"] == "robot"


def _robot_matrix(path):
    """The robot file's transform as a 4x4 matrix, read from its flow lists."""
    import ast
    lines = {k.strip(): v for k, v in (l.split(":", 1) for l in path.read_text().splitlines()
                                       if ":" in l and not l.startswith("#"))}
    m = np.eye(4)
    m[:3, :3] = ast.literal_eval(lines["matrix"].strip())
    m[:3, 3] = ast.literal_eval(lines["translation_m"].strip())
    return m


def test_a_robot_matrix_gives_the_robot_file_s_answer(sample):
    truth = json.loads((sample / "truth.json").read_text())
    _, left, right = _images(sample)
    via_file = _locator(sample, truth["target_size_m"]).locate(left, right)
    m = _robot_matrix(sample / "robot.yaml")
    model = surfgrasp.Model.build(_images(sample)[0], size_m=tuple(truth["target_size_m"]))
    rig = surfgrasp.Rig.load(sample / "rig.yaml")
    via_matrix = surfgrasp.Locator(model, rig, robot=m).locate(left, right)
    np.testing.assert_allclose(via_matrix.robot_xyz_m, via_file.robot_xyz_m, atol=1e-12)
    np.testing.assert_allclose(via_matrix.robot_xyz_m, m[:3, :3] @ via_file.camera_xyz_m
                               + m[:3, 3], atol=1e-12)
    skewed = m.copy()
    skewed[0, 0] = 0.5
    with pytest.raises(ValueError, match="not a rigid transform"):
        surfgrasp.Locator(model, rig, robot=skewed)


def test_not_found_has_the_reason(sample):
    truth = json.loads((sample / "truth.json").read_text())
    _, left, right = _images(sample)
    blank = np.full_like(left, 128)
    r = _locator(sample, truth["target_size_m"], upsampled_retry=False).locate(blank, blank)
    assert not r.found and not r
    assert r.reason and r.camera_xyz_m is None and r.pose is None


def test_four_threads_locating_at_once_give_the_sequential_results(sample):
    truth = json.loads((sample / "truth.json").read_text())
    _, left, right = _images(sample)
    loc = _locator(sample, truth["target_size_m"])
    pairs = [(left, right), (np.ascontiguousarray(left[:, ::-1][:, ::-1]), right),
             (left, right), (left.copy(), right.copy())]
    ref = [loc.locate(l, r).camera_xyz_m for l, r in pairs]
    out = [None] * 4

    def work(k):
        out[k] = loc.locate(*pairs[k]).camera_xyz_m

    ts = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    for a, b in zip(out, ref):
        np.testing.assert_array_equal(a, b)


def test_a_stream_tracks_and_locates_as_locate_pairs_does(cli, sample, tmp_path):
    """A Stream gives, pair by pair, the results of `locate --pairs` on the same images: the
    same frames tracked, found and not, the same positions; an error raises and the stream
    goes on; each stream keeps its own memory."""
    truth = json.loads((sample / "truth.json").read_text())
    size = truth["target_size_m"]
    target, left, right = _images(sample)
    mirrored = (np.ascontiguousarray(left[:, ::-1]), np.ascontiguousarray(right[:, ::-1]))
    for name, img in [("ml.png", mirrored[0]), ("mr.png", mirrored[1])]:
        cv2.imwrite(str(tmp_path / name), img)
    # The sample, its mirror image (no target), the target image (not the rig's size).
    views = {"s": (sample / "left.png", sample / "right.png", left, right),
             "m": (tmp_path / "ml.png", tmp_path / "mr.png", *mirrored),
             "x": (sample / "target.png", sample / "target.png", target, target)}
    order = "sssmssxss"
    (tmp_path / "pairs.txt").write_text(
        "".join("%s %s\n" % views[k][:2] for k in order))
    out = subprocess.run([str(cli), "locate", "--target", str(sample / "target.png"),
                          "--target-size", "%gx%g" % tuple(size), "--rig",
                          str(sample / "rig.yaml"), "--robot", str(sample / "robot.yaml"),
                          "--pairs", str(tmp_path / "pairs.txt"), "--json"],
                         capture_output=True, text=True)
    assert out.returncode == 1 and "1 of 9 pairs" in out.stderr, out.stderr
    expected = [json.loads(line) for line in out.stdout.splitlines()]
    stream = _locator(sample, size).stream()
    for k, exp in zip(order, expected):
        if k == "x":
            assert "error" in exp
            with pytest.raises(surfgrasp.CalibrationError, match="left"):
                stream.locate(*views[k][2:])
            continue
        got = stream.locate(*views[k][2:]).to_dict()
        for key in ("found", "tracked", "upsampled", "reason", "camera_xyz_m", "robot_xyz_m"):
            assert got[key] == exp[key], (k, key)
    tracked = [e.get("tracked") for e in expected]
    assert tracked == [False, True, True, False, False, True, None, True, True], tracked
    # A new stream starts afresh; the locator itself never tracks.
    assert not _locator(sample, size).stream().locate(left, right).tracked
    assert not _locator(sample, size).locate(left, right).tracked


def _shifted(img, dx):
    """`img` moved `dx` pixels along x (negative: to the left), the uncovered columns black."""
    out = np.zeros_like(img)
    if dx < 0:
        out[:, :dx] = img[:, -dx:]
    else:
        out[:, dx:] = img[:, :img.shape[1] - dx]
    return out


def test_a_stamped_stream_tracks_across_dropped_pairs(sample):
    """The target moves 10 px every 0.1 s and the pairs of 0.3-0.7 s never arrive: with
    stamps the pair of 0.8 s is tracked where the target is; counted in calls it is predicted
    50 px short and detected in full. Either way it is found where the locator alone finds it.
    A stamp that is not finite raises, and the stream goes on."""
    truth = json.loads((sample / "truth.json").read_text())
    _, left, right = _images(sample)
    loc = _locator(sample, truth["target_size_m"])
    stamps = [0.0, 0.1, 0.2, 0.8]
    pairs = [(_shifted(left, -round(100 * t)), _shifted(right, -round(100 * t))) for t in stamps]
    stamped, counted = loc.stream(), loc.stream()
    got_stamped = [stamped.locate(l, r, stamp=t) for (l, r), t in zip(pairs, stamps)]
    got_counted = [counted.locate(l, r) for l, r in pairs]
    assert [g.tracked for g in got_stamped] == [False, True, True, True]
    assert [g.tracked for g in got_counted] == [False, True, True, False]
    for (l, r), a, b in zip(pairs, got_stamped, got_counted):
        alone = loc.locate(l, r).camera_xyz_m
        assert a.found and b.found
        assert np.linalg.norm(a.camera_xyz_m - alone) < 5e-4
        assert np.linalg.norm(b.camera_xyz_m - alone) < 5e-4
    for bad in (float("nan"), float("inf")):
        with pytest.raises(ValueError, match="stamp"):
            stamped.locate(*pairs[-1], stamp=bad)
    # The stream goes on, by the time since the pair it last located.
    later = stamped.locate(_shifted(left, -90), _shifted(right, -90), stamp=0.9)
    assert later.tracked and later.found


def test_a_skipped_pair_counts_as_a_frame_that_passed(sample):
    """The target moves 20 px a frame and the fourth pair is lost: told of it with ``skip()``,
    the stream predicts the fifth pair two frames on and tracks it where it is; not told, it
    predicts one frame on, 20 px short (beyond the 12 px an exactly predicted pair before
    allows), and detects in full. Either way the fifth is found where the locator alone
    finds it."""
    truth = json.loads((sample / "truth.json").read_text())
    _, left, right = _images(sample)
    loc = _locator(sample, truth["target_size_m"])
    pairs = [(_shifted(left, -20 * k), _shifted(right, -20 * k)) for k in range(5)]
    told, untold = loc.stream(), loc.stream()
    got_told, got_untold = [], []
    for k, (l, r) in enumerate(pairs):
        if k == 3:
            told.skip()
            continue
        got_told.append(told.locate(l, r))
        got_untold.append(untold.locate(l, r))
    assert [g.tracked for g in got_told] == [False, True, True, True]
    assert [g.tracked for g in got_untold] == [False, True, True, False]
    alone = loc.locate(*pairs[4]).camera_xyz_m
    for g in (got_told[-1], got_untold[-1]):
        assert g.found and np.linalg.norm(g.camera_xyz_m - alone) < 5e-4


def test_threads_sharing_a_stream_take_turns(sample):
    """Four threads on one stream, each with the sample pair: the calls take turns, so the
    first to run is the full detection and the three after it are tracked, whatever the order;
    every one finds the target where the locator alone does."""
    truth = json.loads((sample / "truth.json").read_text())
    _, left, right = _images(sample)
    loc = _locator(sample, truth["target_size_m"])
    alone = loc.locate(left, right).camera_xyz_m
    stream = loc.stream()
    out = [None] * 4

    def work(k):
        out[k] = stream.locate(left, right)

    ts = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    assert all(r.found for r in out)
    assert sorted(r.tracked for r in out) == [False, True, True, True]
    for r in out:
        assert np.linalg.norm(r.camera_xyz_m - alone) < 1e-4


def test_model_save_load_round_trip_locates_the_same(sample, tmp_path):
    truth = json.loads((sample / "truth.json").read_text())
    target, left, right = _images(sample)
    model = surfgrasp.Model.build(target, size_m=tuple(truth["target_size_m"]), name="box")
    model.save(tmp_path / "box.model")
    loaded = surfgrasp.Model.load(tmp_path / "box.model")
    assert loaded.name == "box" and len(loaded) == len(model)
    assert loaded.size_m == tuple(truth["target_size_m"])
    rig = surfgrasp.Rig.load(sample / "rig.yaml")
    a = surfgrasp.Locator(model, rig, robot=sample / "robot.yaml").locate(left, right)
    b = surfgrasp.Locator(loaded, rig, robot=sample / "robot.yaml").locate(left, right)
    np.testing.assert_array_equal(a.camera_xyz_m, b.camera_xyz_m)


def test_several_targets_located_from_python_as_the_cli_locates_them(cli, tmp_path):
    """A list of models finds every instance of every target: the same objects as
    `locate --targets` on the same files, and within a millimetre of the rendering's truth."""
    d = tmp_path / "set"
    run_cli(cli, "synth", "--out", d, "--count", "3", "--seed", "4", "--targets", "2",
            "--instances-max", "2", "--distance", "0.35,0.6", "--max-tilt", "30",
            "--absent-fraction", "0")
    manifest = json.loads((d / "manifest.json").read_text())
    read = lambda p: cv2.imread(str(d / p), cv2.IMREAD_GRAYSCALE)
    models = [surfgrasp.Model.build(read(t["image"]), name=t["name"])
              for t in manifest["targets"]]
    locator = surfgrasp.Locator(models, surfgrasp.Rig.load(d / "rig.yml"),
                                robot=d / "robot.yaml")
    boxes = 0
    for s in manifest["scenes"]:
        result = locator.locate(read(s["left"]), read(s["right"]))
        expected = json.loads(run_cli(cli, "locate", "--targets", d / "targets", "--left",
                                      d / s["left"], "--right", d / s["right"], "--rig",
                                      d / "rig.yml", "--robot", d / "robot.yaml", "--json"))
        strip = lambda objs: [{k: v for k, v in o.items() if k not in ("left", "right")}
                              for o in objs]
        assert strip(result.objects) == strip(expected["objects"]), s["name"]
        assert len(result.objects) == len(s["objects"]), s["name"]
        for truth in s["objects"]:
            near = [o for o in result.objects if o["target"] == truth["target"] and
                    np.linalg.norm(np.subtract(o["camera_xyz_m"], truth["camera_xyz_m"])) < 1e-3]
            assert len(near) == 1, (s["name"], truth["target"])
            assert np.linalg.norm(np.subtract(near[0]["robot_xyz_m"], truth["robot_xyz_m"])) < 1e-3
        boxes += len(s["objects"])
    assert boxes > len(manifest["scenes"]), "the set has scenes with several boxes"
    # Two models of one name cannot be told apart in the results: refused.
    with pytest.raises(Exception, match="name"):
        surfgrasp.Locator([models[0], models[0]], surfgrasp.Rig.load(d / "rig.yml"))
    with pytest.raises(ValueError, match="max_instances"):
        surfgrasp.Locator(models, surfgrasp.Rig.load(d / "rig.yml"), max_instances=0)
    with pytest.raises(ValueError, match="at least one"):
        surfgrasp.Locator([], surfgrasp.Rig.load(d / "rig.yml"))
