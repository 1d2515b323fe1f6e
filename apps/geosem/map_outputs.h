// The files every mapping command writes (geosem fuse, geosem run): OUT/mesh.ply (binary, class
// colours, vertex `label`), OUT/submission.ply (3DRMS: ASCII, per-face colour, labels 1-8) and
// OUT/map.gstsdf, each atomically, and the map file's metadata (pipeline/map_file.h: what
// continuing needs and where the map came from) with this command's line.
#pragma once

#include <string>
#include <vector>

#include "geosem/io/run_layout.h"
#include "geosem/core/class_table.h"
#include "geosem/core/output_guard.h"
#include "geosem/core/timing.h"
#include "geosem/integrate/integrator.h"
#include "geosem/io/ply.h"
#include "geosem/map/map_io.h"
#include "geosem/mesh/mesher.h"
#include "geosem/pipeline/map_file.h"
#include "run_context.h"

namespace geosem::cli {

// OUT/mesh.ply and OUT/submission.ply; returns the submission mesh. The map file is written by
// SaveRunMap from Mapper::Finish's before-filter callback (the map as fused, without a copy).
inline TriangleMesh WriteMeshOutputs(const std::string& out, const TriangleMesh& mesh) {
  WriteLabelledMeshPly(io::run_layout::RunFile(out, io::run_layout::kMesh), mesh);
  TriangleMesh sub = MakeSubmissionMesh(mesh);
  io::PlyWriteOptions po;
  po.format = io::PlyFormat::kAscii;
  io::WritePlyMesh(io::run_layout::RunFile(out, io::run_layout::kSubmission), sub, po);
  return sub;
}

using pipeline::MapInput;

// The metadata JSON of a map this command writes (pipeline/map_file.h), with its command line.
inline std::string MapMetadata(const TsdfMap& map, const IntegratorOptions& io, MapInput in,
                               const std::string& previous = "", double mesh_min_weight = -1) {
  in.command = CurrentRunInfo().command_line;
  in.version = CurrentRunInfo().version;
  return pipeline::MapMetadata(map, io, in, previous, mesh_min_weight);
}

}  // namespace geosem::cli
