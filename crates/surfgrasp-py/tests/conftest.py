"""Shared fixtures: the third-party data folder and the command-line binary.

The data is read from ``$SURFGRASP_DATA`` or ``../shared/data`` beside the repository. Tests
that need it skip when it is absent, unless ``CI=true`` or ``SURFGRASP_REQUIRE_DATA=1``, where
a missing folder fails (as in the Rust tests).
"""

import os
import pathlib
import subprocess

import pytest

REPO = pathlib.Path(__file__).resolve().parents[3]
HERE = pathlib.Path(__file__).resolve().parent


def _required() -> bool:
    return os.environ.get("CI") == "true" or os.environ.get("SURFGRASP_REQUIRE_DATA") == "1"


@pytest.fixture(scope="session")
def data_dir() -> pathlib.Path:
    d = pathlib.Path(os.environ.get("SURFGRASP_DATA", REPO.parent / "shared" / "data"))
    if not d.is_dir():
        if _required():
            pytest.fail("the shared data folder %s is missing (set SURFGRASP_DATA)" % d)
        pytest.skip("no shared data folder at %s" % d)
    return d


@pytest.fixture(scope="session")
def cli() -> pathlib.Path:
    """The `surfgrasp` binary: $SURFGRASP_BIN, else the workspace's release or test build."""
    if "SURFGRASP_BIN" in os.environ:
        return pathlib.Path(os.environ["SURFGRASP_BIN"])
    for p in (REPO / "target" / "release" / "surfgrasp", REPO / "target" / "debug" / "surfgrasp"):
        if p.exists():
            return p
    pytest.fail("no surfgrasp binary: build it (cargo build --release) or set SURFGRASP_BIN")


def run_cli(cli_path, *args) -> str:
    out = subprocess.run([str(cli_path), *map(str, args)], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    return out.stdout
