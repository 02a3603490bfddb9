"""The README's Python example runs as written, on the built-in sample's files."""

import pathlib
import re
import shutil

from conftest import REPO, run_cli


def test_the_readme_example_runs(cli, data_dir, tmp_path, monkeypatch, capsys):
    text = (REPO / "README.md").read_text()
    code = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    run_cli(cli, "locate", "--save-sample", tmp_path)
    shutil.copy(data_dir / "opencv-box" / "box.png", tmp_path / "box.png")
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "README.md", "exec"), {})
    printed = capsys.readouterr().out.strip()
    # The sample's robot-frame truth, from the file the CLI wrote.
    import json
    truth = json.loads(pathlib.Path("truth.json").read_text())["robot_xyz_m"]
    got = [float(v) for v in re.findall(r"-?\d+\.\d+(?:e-?\d+)?", printed)]
    assert len(got) == 3, printed
    assert max(abs(a - b) for a, b in zip(got, truth)) < 1e-3, (got, truth)
