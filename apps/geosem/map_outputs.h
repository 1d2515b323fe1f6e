// The files every mapping command writes (geosem fuse, geosem run): OUT/mesh.ply (binary, class
// colours, vertex `label`), OUT/submission.ply (3DRMS: ASCII, per-face colour, labels 1-8) and
// OUT/map.gstsdf, each atomically. Returns the submission mesh.
#pragma once

#include <string>

#include "geosem/io/ply.h"
#include "geosem/map/map_io.h"
#include "geosem/mesh/mesher.h"

namespace geosem::cli {

inline TriangleMesh WriteMapOutputs(const std::string& out, const TriangleMesh& mesh, const TsdfMap& map) {
  WriteLabelledMeshPly(out + "/mesh.ply", mesh);
  TriangleMesh sub = MakeSubmissionMesh(mesh);
  io::PlyWriteOptions po;
  po.format = io::PlyFormat::kAscii;
  io::WritePlyMesh(out + "/submission.ply", sub, po);
  SaveMap(out + "/map" + kMapFileExtension, map);
  return sub;
}

}  // namespace geosem::cli
