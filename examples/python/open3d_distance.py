"""Hand geosem's mesh to Open3D and measure its distance to the GT cloud there.

Fuses a sequence's GT depth and labels with geosem.Mapper, builds an
open3d.geometry.TriangleMesh from the arrays (class colours per vertex), computes every GT
point's distance to it with Open3D's RaycastingScene, and prints it beside geosem's own
3DRMS evaluation of the same mesh.

    PYTHONPATH=build/python python3 examples/python/open3d_distance.py SEQUENCE [GT.ply]
"""
import sys

import numpy as np
import open3d as o3d

import geosem

seq = geosem.Sequence(sys.argv[1])
gt_path = sys.argv[2] if len(sys.argv) > 2 else seq.gt_cloud
mapper = geosem.Mapper(voxel=0.03)
for i in range(len(seq)):
    for cam in seq.cameras[::2]:
        f = seq.frame(cam, i)
        mapper.integrate(f.depth, f.K, f.cam_from_world, labels=f.labels)
vertices, faces, labels = mapper.mesh()

# geosem's arrays straight into Open3D (float64 / int32 vectors).
palette = geosem.class_colors()
mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(vertices.astype(np.float64)),
                                 o3d.utility.Vector3iVector(faces))
mesh.vertex_colors = o3d.utility.Vector3dVector(np.array([palette[int(l)] for l in labels]) / 255.0)
print(f"open3d mesh: {len(mesh.vertices)} vertices, {len(mesh.triangles)} triangles, "
      f"area {mesh.get_surface_area():.2f} m^2")

gt = geosem.read_ply(gt_path)
scene = o3d.t.geometry.RaycastingScene()
scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(mesh))
d = scene.compute_distance(o3d.core.Tensor(gt["vertices"], dtype=o3d.core.Dtype.Float32)).numpy()
print(f"GT -> mesh distance (Open3D): median {np.median(d) * 100:.2f} cm, "
      f"{100 * np.mean(d < 0.05):.1f} % of {len(d)} GT points within 5 cm")

r = geosem.eval_mesh(vertices, faces, labels, gt["vertices"], gt["vertex_labels"])
print(f"geosem eval_mesh: 3DRMS accuracy {r['rdms']['accuracy_m'] * 100:.2f} cm, "
      f"completeness {100 * r['rdms']['completeness']:.1f} %")
