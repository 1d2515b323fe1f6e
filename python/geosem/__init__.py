"""geosem: semantic 3D maps from a moving stereo rig, from Python.

The same C++ library as the `geosem` command (no second implementation): read 3DRMS-layout
sequences, run stereo and the co-learning network, fuse depth and class probabilities into a
semantic TSDF, mesh it, save and continue maps, evaluate meshes against a GT cloud.

    import geosem
    seq = geosem.Sequence("clear_0288")
    mapper = geosem.Mapper(voxel=0.03)
    for i in range(len(seq)):
        f = seq.frame(0, i)
        mapper.integrate(f.depth, f.K, f.cam_from_world, labels=f.labels)
    vertices, faces, labels = mapper.mesh()

Arrays: NumPy in and out; outputs own their buffers without a copy. Errors in files or
settings raise geosem.Error (a RuntimeError) with the CLI's one-line message; arrays of the
wrong shape or dtype raise ValueError naming the argument. docs/python.md has the details.
"""
from ._geosem import (  # noqa: F401
    HAVE_NETWORK,
    Error,
    Frame,
    Mapper,
    Pipeline,
    Sequence,
    __version__,
    class_colors,
    class_names,
    eval_mesh,
    keep_freed_memory,
    read_dmap,
    read_ply,
    stereo,
    write_dmap,
    write_ply,
)

Error.__doc__ = "Invalid input or configuration: the CLI's one-line message, naming the file or setting."

__all__ = [
    "Error", "Frame", "Mapper", "Pipeline", "Sequence", "class_colors", "class_names", "eval_mesh",
    "keep_freed_memory", "read_dmap", "read_ply", "stereo", "write_dmap", "write_ply", "HAVE_NETWORK", "__version__",
]

if HAVE_NETWORK:
    from ._geosem import Predictor  # noqa: F401

    __all__.append("Predictor")
