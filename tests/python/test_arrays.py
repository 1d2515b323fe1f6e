"""Arrays in and out: views where promised, conversions where safe, ValueError otherwise;
file errors as geosem.Error; the GIL released during work; Ctrl-C between pairs."""
import os
import pathlib
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import geosem


@pytest.fixture(scope="module")
def seq(sequence):
    return geosem.Sequence(str(sequence))


@pytest.fixture(scope="module")
def frame(seq):
    return seq.frame(0, 0)


def test_sequence_layout(seq):
    assert len(seq) == 3 and seq.cameras == list(range(10))
    f = seq.frame(3, -1)
    assert f.name.endswith(f"vcam_3_f{seq.frame_numbers[-1]:05d}") and f.cam == 3
    assert f.rgb.shape == (120, 160, 3) and f.rgb.dtype == np.uint8
    assert f.depth.dtype == np.float32 and f.labels.dtype == np.uint8
    assert f.K.shape == (3, 3) and f.cam_from_world.shape == (4, 4)
    R = f.cam_from_world[:3, :3]
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-12)
    with pytest.raises(IndexError):
        seq.frame(0, 3)
    with pytest.raises(IndexError):
        seq.frame(10, 0)


def test_frame_arrays_are_views_of_the_frame(frame):
    a, b = frame.rgb, frame.rgb
    assert np.shares_memory(a, b) and a.base is frame  # no copy: both view the frame's image
    assert np.shares_memory(frame.depth, frame.depth) and frame.depth.base is frame
    del frame  # the arrays keep the frame alive
    assert a.sum() > 0


def test_outputs_own_their_buffers_without_a_copy(seq, frame):
    m = geosem.Mapper(min_weight=1)
    m.integrate(frame.depth, frame.K, frame.cam_from_world, labels=frame.labels)
    v, f, l = m.mesh()
    for a in (v, f, l):
        assert type(a.base).__name__ == "PyCapsule"  # the C++ vector itself, moved out
        assert a.flags.c_contiguous
    assert v.dtype == np.float32 and f.dtype == np.int32 and l.dtype == np.uint8
    assert len(f) > 1000 and f.max() < len(v) and v.shape[1] == 3
    d = geosem.stereo(frame.rgb, seq.frame(1, 0).rgb, frame.K, 0.1)
    assert type(d.base).__name__ == "PyCapsule" and d.dtype == np.float32


def mesh_after(depth, frame, **kw):
    m = geosem.Mapper(min_weight=1)  # one frame: every voxel is seen once
    m.integrate(depth, frame.K, frame.cam_from_world, **kw)
    mesh = m.mesh()
    assert len(mesh[1]) > 1000
    return mesh


def test_safe_conversions_give_the_same_map(frame):
    ref = mesh_after(frame.depth, frame, labels=frame.labels)
    for depth in (frame.depth.astype(np.float64), np.asfortranarray(frame.depth), frame.depth[:, ::-1][:, ::-1]):
        got = mesh_after(depth, frame, labels=frame.labels.astype(np.int64))
        assert all(np.array_equal(x, y) for x, y in zip(got, ref))


def test_nan_and_inf_depth_are_no_depth(frame):
    holes = frame.depth.copy()
    holes[::3] = 0
    bad = frame.depth.copy()
    bad[::3] = np.nan
    bad[1::6] = np.where(np.arange(bad.shape[1]) % 2 == 0, np.inf, bad[1::6])
    bad_holes = bad.copy()
    bad_holes[~np.isfinite(bad_holes)] = 0
    got, ref = mesh_after(bad, frame), mesh_after(bad_holes, frame)
    assert all(np.array_equal(x, y) for x, y in zip(got, ref))


@pytest.mark.parametrize("call, message", [
    (lambda f, m: m.integrate(f.depth.astype(np.uint16), f.K, f.cam_from_world), "depth: expected float32"),
    (lambda f, m: m.integrate(f.depth[..., None], f.K, f.cam_from_world), "depth: expected an H x W"),
    (lambda f, m: m.integrate(None, f.K, f.cam_from_world), "depth: expected an array"),
    (lambda f, m: m.integrate(f.depth, np.eye(2), f.cam_from_world), "K: expected a 3 x 3"),
    (lambda f, m: m.integrate(f.depth, np.eye(3) * 2, f.cam_from_world), "K: expected a pinhole"),
    (lambda f, m: m.integrate(f.depth, f.K, 2 * f.cam_from_world), "cam_from_world: last row"),
    (lambda f, m: m.integrate(f.depth, f.K, f.cam_from_world + np.diag([1e-5, 0, 0, 0])), "not orthonormal"),
    (lambda f, m: m.integrate(f.depth, f.K, f.cam_from_world, labels=np.full((120, 160), 12, np.uint8)), "above 11"),
    (lambda f, m: m.integrate(f.depth, f.K, f.cam_from_world, labels=f.labels.astype(float)), "labels: expected integer"),
    (lambda f, m: m.integrate(f.depth, f.K, f.cam_from_world, labels=f.labels[:10]), "labels: is 160x10"),
    (lambda f, m: m.integrate(f.depth, f.K, f.cam_from_world, scores=np.zeros((120, 160, 3), np.float32)), "3 channels"),
    (lambda f, m: m.integrate(f.depth, f.K, f.cam_from_world, scores=np.full((120, 160, 9), np.nan, np.float32)), "finite"),
    (lambda f, m: geosem.stereo(f.rgb.astype(float), f.rgb, f.K, 0.1), "left: expected uint8"),
    (lambda f, m: geosem.stereo(f.rgb, f.rgb[:10], f.K, 0.1), "right: is 160x10"),
    (lambda f, m: geosem.stereo(f.rgb, f.rgb, f.K, -0.1), "baseline_m: must be > 0"),
    (lambda f, m: geosem.write_ply("x.ply", np.zeros((3, 3), np.float32), np.array([[0, 1, 3]])), "names vertex 3 of 3"),
])
def test_bad_arrays_raise_value_error_naming_the_argument(frame, call, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(")):
        call(frame, geosem.Mapper())


def test_file_errors_raise_geosem_error_with_the_clis_message(sequence, fused, tmp_path):
    assert issubclass(geosem.Error, RuntimeError)
    with pytest.raises(geosem.Error, match="nope.ply: cannot open"):
        geosem.read_ply(str(tmp_path / "nope.ply"))
    dmap = next((sequence / "vcam_0").glob("*_dmap.bin"))
    with pytest.raises(geosem.Error, match="expected 40000"):
        geosem.read_dmap(str(dmap), 100, 100)
    cut = tmp_path / "cut.gstsdf"
    cut.write_bytes((fused / "map.gstsdf").read_bytes()[:1000])
    with pytest.raises(geosem.Error, match="cut.gstsdf: truncated map file"):
        geosem.Mapper.load(str(cut))
    with pytest.raises(geosem.Error, match="sequence folder does not exist"):
        geosem.Sequence(str(tmp_path / "nope"))
    with pytest.raises(geosem.Error, match="--gradient needs --filter"):
        geosem.Pipeline(filter="none", gradient=0.1)
    with pytest.raises(TypeError, match="voxell"):
        geosem.Pipeline(voxell=0.1)
    # Nothing is left behind by a failed write.
    with pytest.raises(ValueError):
        geosem.write_ply(str(tmp_path / "bad.ply"), np.zeros((3, 3), np.float32), np.array([[0, 1, 3]]))
    assert not list(tmp_path.glob("bad.ply*"))


def test_files_round_trip(tmp_path, frame):
    geosem.write_dmap(str(tmp_path / "d.bin"), frame.depth)
    assert np.array_equal(geosem.read_dmap(str(tmp_path / "d.bin"), 160, 120), frame.depth)
    v, f, l = mesh_after(frame.depth, frame, labels=frame.labels)
    geosem.write_ply(str(tmp_path / "m.ply"), v, f, l)
    back = geosem.read_ply(str(tmp_path / "m.ply"))
    assert np.array_equal(back["vertices"], v) and np.array_equal(back["faces"], f)
    assert np.array_equal(back["vertex_labels"], l)


def test_the_gil_is_released_during_work(seq):
    """While a thread is inside the library, the main thread keeps running Python."""
    left, right = seq.frame(0, 0), seq.frame(1, 0)
    big_l = np.ascontiguousarray(np.tile(left.rgb, (4, 4, 1)))
    big_r = np.ascontiguousarray(np.tile(right.rgb, (4, 4, 1)))
    K = left.K.copy()
    K[0, 0] *= 4; K[1, 1] *= 4; K[0, 2] = 320; K[1, 2] = 240
    inside = threading.Event()
    done = threading.Event()

    def work():
        inside.set()
        for _ in range(3):
            geosem.stereo(big_l, big_r, K, 0.1, method="elas")
        done.set()

    t = threading.Thread(target=work)
    t.start()
    inside.wait()
    spins = 0
    start = time.perf_counter()
    while not done.is_set():
        spins += 1
    elapsed = time.perf_counter() - start
    t.join()
    # Holding the GIL, the worker would let the main thread run only between its calls.
    assert elapsed > 0.05 and spins > 10000, (elapsed, spins)


def test_ctrl_c_in_a_pipeline_loop_raises_keyboard_interrupt(sequence, tmp_path):
    script = tmp_path / "loop.py"
    script.write_text(f"""
import sys, geosem
seq = geosem.Sequence({str(sequence)!r})
p = geosem.Pipeline(depth="sgbm", labels="none")
left, right = seq.frame(0, 0), seq.frame(1, 0)
print("looping", flush=True)
try:
    while True:
        p.process(left.rgb, right.rgb, left.K, 0.1, left.cam_from_world)
except KeyboardInterrupt:
    print("interrupted", flush=True)
    sys.exit(3)
""")
    env = dict(os.environ)
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    assert proc.stdout.readline().strip() == "looping"
    time.sleep(1.0)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 3 and "interrupted" in out, err


def test_one_mapper_from_two_threads_is_serialised(seq):
    """Calls on one Mapper from two threads take turns (a mutex per mapper): every frame is fused
    whole, and fusing the same frames in one thread gives the same map when the order is kept."""
    frames = [seq.frame(cam, i) for i in range(len(seq)) for cam in (0, 2, 4, 6, 8)]
    shared = geosem.Mapper()
    errors = []

    def work(part):
        try:
            for f in part:
                shared.integrate(f.depth, f.K, f.cam_from_world, labels=f.labels)
        except Exception as e:  # pragma: no cover - reported below
            errors.append(e)

    threads = [threading.Thread(target=work, args=(frames[k::2],)) for k in (0, 1)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors and shared.info()["frames"] == len(frames)
    one = geosem.Mapper()
    for f in frames:
        one.integrate(f.depth, f.K, f.cam_from_world, labels=f.labels)
    a, b = shared.info(), one.info()
    assert a["blocks"] == b["blocks"]  # the same voxels are touched, whatever the order
    assert abs(a["voxels_observed"] - b["voxels_observed"]) <= 0.001 * b["voxels_observed"]


def test_keep_freed_memory_takes_effect_and_changes_no_result(frame):
    """The allocator setting is process-wide and only about speed: the same map before and after."""
    import platform

    def crc():
        m = geosem.Mapper(min_weight=1)
        m.integrate(frame.depth, frame.K, frame.cam_from_world, labels=frame.labels)
        return m.info()["voxel_data_crc32"]

    before = crc()
    assert geosem.keep_freed_memory() == (platform.libc_ver()[0] == "glibc")
    assert crc() == before
