"""Map a 3DRMS-layout sequence in 20 lines: geosem run's stages, pair by pair, from Python.

    PYTHONPATH=build/python python3 examples/python/map_sequence.py SEQUENCE OUT.ply [--depth sgbm]
"""
import argparse, time
import numpy as np
import geosem

ap = argparse.ArgumentParser()
ap.add_argument("sequence"); ap.add_argument("out"); ap.add_argument("--depth", default="net")
a = ap.parse_args()
seq = geosem.Sequence(a.sequence)
pipe = geosem.Pipeline(depth=a.depth, labels="net" if geosem.HAVE_NETWORK else "gt", min_weight=2)
t0 = time.time()
for i in range(len(seq)):
    for pair in range(len(seq.cameras) // 2):                     # pair k = cameras 2k, 2k+1
        left, right = seq.frame(2 * pair, i), seq.frame(2 * pair + 1, i)
        baseline = np.linalg.norm((right.cam_from_world @ np.linalg.inv(left.cam_from_world))[:3, 3])
        pipe.process(left.rgb, right.rgb, left.K, baseline, left.cam_from_world, gt_labels=left.labels)
    print(f"rig position {i + 1}/{len(seq)}: {time.time() - t0:.1f} s", flush=True)
vertices, faces, labels = pipe.mesh()
geosem.write_ply(a.out, vertices, faces, labels)
print(f"{len(vertices)} vertices, {len(faces)} faces -> {a.out}")
