#!/usr/bin/env python3
"""What a Python loop over geosem.Mapper costs beside `geosem fuse` on the same frames.

Both fuse the same depth maps and GT labels (cameras 0,2,4,6,8 of the first FRAMES rig
positions) into the same map (checked: equal voxel CRC). Per depth map, both times count
reading the frame (_cam.txt, the image size, _dmap.bin, _gtr.png; no RGB) and integrating it: fuse's timings.json
gives its load_ms and integrate_ms per map; the Python loop times seq.frame() + integrate()
with the module's own conversions. Runs alternate, REPS each; medians per depth map and their
ratio, with the CPU model and the machine's NumPy SGEMM rate measured in the same run.

    PYTHONPATH=build/python python3 bench/python_overhead.py [SEQUENCE] [--frames 20] [--reps 3]
    (no SEQUENCE: a 640x480 garden is generated into a temporary folder)
"""
import argparse
import json
import os
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

import geosem

REPO = pathlib.Path(__file__).resolve().parents[1]
CAMS = [0, 2, 4, 6, 8]


def sgemm_gflops(n=1024, reps=5):
    a = np.random.rand(n, n).astype(np.float32)
    b = np.random.rand(n, n).astype(np.float32)
    a @ b
    best = min(_timed(lambda: a @ b) for _ in range(reps))
    return 2 * n ** 3 / best / 1e9


def _timed(fn):
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def cpu_model():
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
        return next(l.split(":", 1)[1].strip() for l in out.splitlines() if l.startswith("Model name"))
    except Exception:
        return "unknown"


def run_fuse(binary, seq, frames, out):
    first, last = frames[0], frames[-1]
    subprocess.run([binary, "fuse", "--sequence", seq, "--first-frame", str(first), "--last-frame", str(last),
                    "--min-weight", "2", "--out", out, "--quiet", "--overwrite"], check=True, capture_output=True)
    t = json.loads((pathlib.Path(out) / "timings.json").read_text())
    per_map = [l + i for l, i in zip(t["load_ms"], t["integrate_ms"])]
    return per_map, out


def run_python(seq_path, indices):
    seq = geosem.Sequence(seq_path)
    m = geosem.Mapper(min_weight=2)
    per_map = []
    for i in indices:
        for cam in CAMS:
            t = time.perf_counter()
            f = seq.frame(cam, i, rgb=False)  # fuse reads no RGB either
            m.integrate(f.depth, f.K, f.cam_from_world, labels=f.labels)
            per_map.append((time.perf_counter() - t) * 1e3)
    return per_map, m


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("sequence", nargs="?")
    ap.add_argument("--frames", type=int, default=20)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--bin", default=os.environ.get("GEOSEM_BIN", str(REPO / "build" / "geosem")))
    ap.add_argument("--json", help="write the numbers here")
    a = ap.parse_args()
    tmp = tempfile.TemporaryDirectory(prefix="geosem_pybench_")
    seq_path = a.sequence
    if not seq_path:
        subprocess.run([a.bin, "synth", "--scene", "288", "--frames", str(a.frames), "--out", tmp.name + "/data",
                        "--quiet"], check=True)
        seq_path = tmp.name + "/data/clear_0288"
    seq = geosem.Sequence(seq_path)
    indices = list(range(min(a.frames, len(seq))))
    frames = [seq.frame_numbers[i] for i in indices]
    gflops_before = sgemm_gflops()
    fuse_runs, py_runs = [], []
    for rep in range(a.reps):
        fz, out = run_fuse(a.bin, seq_path, frames, tmp.name + "/fuse")
        py, mapper = run_python(seq_path, indices)
        fuse_runs.append(statistics.median(fz))
        py_runs.append(statistics.median(py))
        print(f"rep {rep + 1}/{a.reps}: per depth map, fuse {fuse_runs[-1]:.2f} ms, python {py_runs[-1]:.2f} ms",
              flush=True)
    gflops_after = sgemm_gflops()
    crc = subprocess.run([a.bin, "map", "info", "--map", out + "/map.gstsdf"], capture_output=True, text=True).stdout
    fuse_crc = int(next(l for l in crc.splitlines() if "CRC-32" in l).split()[-1], 16)
    same = fuse_crc == mapper.info()["voxel_data_crc32"]
    f0 = seq.frame(0, 0)
    r = {
        "cpu": cpu_model(), "cores": os.cpu_count(), "sgemm_gflops": [round(gflops_before, 1), round(gflops_after, 1)],
        "sequence": seq_path, "image": [f0.width, f0.height], "depth_maps": len(indices) * len(CAMS), "reps": a.reps,
        "fuse_ms_per_map_median": statistics.median(fuse_runs), "python_ms_per_map_median": statistics.median(py_runs),
        "fuse_ms_per_map_runs": fuse_runs, "python_ms_per_map_runs": py_runs, "same_map": same,
    }
    r["ratio"] = r["python_ms_per_map_median"] / r["fuse_ms_per_map_median"]
    print(f"{r['cpu']}, {r['cores']} cores, SGEMM {gflops_before:.0f} / {gflops_after:.0f} GFLOP/s; "
          f"{r['depth_maps']} depth maps of {f0.width}x{f0.height}, median of {a.reps} runs per depth map (load + integrate): "
          f"geosem fuse {r['fuse_ms_per_map_median']:.2f} ms, Python loop {r['python_ms_per_map_median']:.2f} ms, "
          f"ratio {r['ratio']:.3f}; same map: {same}")
    if a.json:
        pathlib.Path(a.json).write_text(json.dumps(r, indent=1) + "\n")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
