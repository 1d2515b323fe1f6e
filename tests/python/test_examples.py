"""Every example of examples/python/ runs on the tiny generated garden and says what it promises."""
import os
import pathlib
import subprocess
import sys

import pytest

import geosem

EXAMPLES = pathlib.Path(__file__).resolve().parents[2] / "examples" / "python"


def run_example(name, *args):
    r = subprocess.run([sys.executable, str(EXAMPLES / name), *map(str, args)], capture_output=True, text=True,
                       env=dict(os.environ), timeout=600)
    assert r.returncode == 0, r.stderr
    return r.stdout


def test_map_sequence(sequence, ran, tmp_path):
    out = run_example("map_sequence.py", sequence, tmp_path / "mesh.ply")
    assert "rig position 3/3" in out
    mesh = geosem.read_ply(str(tmp_path / "mesh.ply"))
    assert len(mesh["faces"]) > 1000
    if geosem.HAVE_NETWORK:  # the same stages as geosem run: the same mesh
        ref = geosem.read_ply(str(ran / "mesh.ply"))
        assert (mesh["vertices"] == ref["vertices"]).all() and (mesh["faces"] == ref["faces"]).all()


def test_open3d_distance(sequence):
    pytest.importorskip("open3d")
    out = run_example("open3d_distance.py", sequence)
    assert "open3d mesh:" in out and "GT -> mesh distance (Open3D)" in out and "3DRMS accuracy" in out


def test_own_model_scores(sequence):
    out = run_example("own_model_scores.py", sequence)
    share = float(out.split("labels agree with the GT-label mesh at ")[1].split(" %")[0])
    assert share > 30  # a colour classifier fitted on one view: far better than chance (1 in 9)
