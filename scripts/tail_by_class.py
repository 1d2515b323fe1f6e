#!/usr/bin/env python3
"""Where a run's accuracy tail is: the mesh vertices above the 90 % quantile of their distance to
the GT cloud (heat/mesh_to_gt.ply's scalar, eval mesh --heatmaps), counted by their label in
mesh.ply. Plain Python (binary or ASCII PLY, vertex element only).
  tail_by_class.py RUN_DIR [RUN_DIR...]   -> one JSON line per run"""
import json, struct, sys

NAMES = {1: "Grass", 2: "Ground", 3: "Pavement", 4: "Hedge", 5: "Topiary", 6: "Rose", 7: "Obstacle", 8: "Tree", 9: "Background"}
FMT = {"float": "f", "float32": "f", "double": "d", "uchar": "B", "uint8": "B", "char": "b", "int": "i", "int32": "i",
       "uint": "I", "short": "h", "ushort": "H"}


def read_vertices(path):
    with open(path, "rb") as f:
        header, props, n, fmt = [], [], 0, "ascii"
        in_vertex = False
        while True:
            line = f.readline().decode().strip()
            if line.startswith("format"):
                fmt = line.split()[1]
            elif line.startswith("element"):
                in_vertex = line.split()[1] == "vertex"
                if in_vertex:
                    n = int(line.split()[2])
            elif line.startswith("property") and in_vertex:
                _, t, name = line.split()
                props.append((name, t))
            elif line == "end_header":
                break
        cols = {p[0]: [] for p in props}
        if fmt == "ascii":
            for _ in range(n):
                v = f.readline().split()
                for (name, t), x in zip(props, v):
                    cols[name].append(float(x))
        else:
            rec = "<" + "".join(FMT[t] for _, t in props)
            size = struct.calcsize(rec)
            data = f.read(size * n)
            for i in range(n):
                for (name, _), x in zip(props, struct.unpack_from(rec, data, i * size)):
                    cols[name].append(x)
    return cols


for run in sys.argv[1:]:
    mesh = read_vertices(run + "/mesh.ply")
    heat = read_vertices(run + "/heat/mesh_to_gt.ply")
    dist_name = [k for k in heat if k not in ("x", "y", "z", "red", "green", "blue")][0]
    d, labels = heat[dist_name], mesh["label"]
    assert len(d) == len(labels), (len(d), len(labels))
    q = sorted(d)[int(0.9 * len(d))]
    tail = [int(l) for x, l in zip(d, labels) if x > q]
    share = {NAMES.get(c, str(c)): round(tail.count(c) / len(tail), 4) for c in sorted(set(tail))}
    print(json.dumps({"run": run, "vertices": len(d), "q90_m": q, "tail_vertices": len(tail), "tail_share": share,
                      "hedge_topiary_share": round(share.get("Hedge", 0) + share.get("Topiary", 0), 4)}))
