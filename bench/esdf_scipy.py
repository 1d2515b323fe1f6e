#!/usr/bin/python3
"""SciPy's Euclidean distance transform on the occupancy grid geosem's ESDF starts from, timed in
the same run as the machine's SGEMM (the reference figure), and compared voxel by voxel with the
ESDF's distances at geosem's random sample (scripts/bench_esdf.sh writes both files).

  esdf_scipy.py OCC.npy SAMPLE.csv MAX_DISTANCE_VOXELS REPS OUT.json
Needs Debian's python3-numpy and python3-scipy (scripts/install-deps.sh --bench): run it with
/usr/bin/python3."""
import json
import resource
import statistics
import sys
import time

import numpy as np
import scipy
import scipy.ndimage as ndimage


def sgemm_gflops(n=2048, reps=5):
    a = np.random.default_rng(0).standard_normal((n, n), dtype=np.float32)
    b = np.random.default_rng(1).standard_normal((n, n), dtype=np.float32)
    a @ b  # warm up
    times = []
    for _ in range(reps):
        t = time.perf_counter()
        a @ b
        times.append(time.perf_counter() - t)
    return 2.0 * n ** 3 / statistics.median(times) / 1e9


def main():
    occ_path, sample_path, max_vox, reps, out = sys.argv[1], sys.argv[2], float(sys.argv[3]), int(sys.argv[4]), sys.argv[5]
    occ = np.load(occ_path)
    free = occ == 0
    times = []
    for _ in range(reps):
        t = time.perf_counter()
        edt = ndimage.distance_transform_edt(free)
        times.append(time.perf_counter() - t)
    peak_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    # The ESDF's distances (to sub-voxel surface points) against SciPy's (to the centres of the
    # occupied voxels): they may differ by up to one voxel's half-diagonal (0.87 voxel).
    rows = np.loadtxt(sample_path, delimiter=',', skiprows=1)
    k, j, i = rows[:, 0].astype(int), rows[:, 1].astype(int), rows[:, 2].astype(int)
    ours, theirs = rows[:, 3], edt[k, j, i]
    inside = theirs <= max_vox
    both = inside & (ours >= 0)
    diff = np.abs(ours[both] - theirs[both])
    result = {
        'scipy_version': scipy.__version__,
        'numpy_version': np.__version__,
        'grid_shape_zyx': list(occ.shape),
        'grid_voxels': int(occ.size),
        'occupied_voxels': int(occ.sum()),
        'scipy_edt_s_median': statistics.median(times),
        'scipy_edt_s_all': times,
        'scipy_peak_rss_mb': peak_kb / 1024.0,
        'scipy_voxels_within_max_distance': int((edt <= max_vox).sum()),
        'sample_voxels_within_max_distance': int(inside.sum()),
        'sample_voxels_the_esdf_misses': int((inside & (ours < 0)).sum()),
        'sample_abs_difference_voxels_median': float(np.median(diff)) if diff.size else None,
        'sample_abs_difference_voxels_max': float(diff.max()) if diff.size else None,
        'sample_fraction_within_one_voxel': float((diff <= 1.0).mean()) if diff.size else None,
        'sgemm_gflops': sgemm_gflops(),
    }
    with open(out, 'w') as f:
        json.dump(result, f, indent=2)
    print(json.dumps(result, indent=2))


if __name__ == '__main__':
    main()
