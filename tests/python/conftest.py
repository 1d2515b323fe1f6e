"""Fixtures for the Python module's tests: a tiny generated garden and the CLI's outputs on it.

The module is imported from build/python (ctest sets PYTHONPATH); the CLI binary is $GEOSEM_BIN
(default build/geosem). Every CLI output the tests compare against is made here, once per
session, in a temporary folder.
"""
import os
import pathlib
import subprocess

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]


def geosem_bin():
    return os.environ.get("GEOSEM_BIN", str(REPO / "build" / "geosem"))


def cli(*args, cwd=None):
    """Runs the geosem CLI; fails the test with its stderr when it fails."""
    r = subprocess.run([geosem_bin(), *map(str, args)], cwd=cwd, capture_output=True, text=True)
    if r.returncode != 0:
        raise AssertionError(f"geosem {' '.join(map(str, args))} failed ({r.returncode}): {r.stderr.strip()}")
    return r


@pytest.fixture(scope="session")
def work(tmp_path_factory):
    return tmp_path_factory.mktemp("geosem_python")


@pytest.fixture(scope="session")
def sequence(work):
    """A generated garden: scene 5, 3 rig positions, 10 cameras at 160 x 120, with its GT cloud."""
    cli("synth", "--scene", 5, "--frames", 3, "--width", 160, "--height", 120, "--out", work / "data", "--quiet")
    return work / "data" / "clear_0005"


@pytest.fixture(scope="session")
def fused(work, sequence):
    """geosem fuse with GT depth and labels (its default cameras 0,2,4,6,8), evidence filter 2."""
    out = work / "fuse"
    cli("fuse", "--sequence", sequence, "--min-weight", 2, "--out", out, "--quiet")
    return out


@pytest.fixture(scope="session")
def ran(work, sequence):
    """geosem run with its defaults (network depth and labels, pairs 0-4), evidence filter 2."""
    out = work / "run"
    cli("run", "--sequence", sequence, "--min-weight", 2, "--no-eval", "--save-frames", 3, "--out", out, "--quiet")
    return out
