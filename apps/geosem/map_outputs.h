// The files every mapping command writes (geosem fuse, geosem run): OUT/mesh.ply (binary, class
// colours, vertex `label`), OUT/submission.ply (3DRMS: ASCII, per-face colour, labels 1-8) and
// OUT/map.gstsdf, each atomically, and the map file's metadata (map/map_io.h format 2).
//
// The map file holds the map as fused, before the evidence filter, so that it can be continued
// (geosem run --map-in), merged (geosem map merge) and re-meshed at another threshold (geosem map
// mesh). Its metadata records what continuing needs (truncation, range, weighting, weight cap,
// class table) and where it came from: one entry per run that integrated into it (sequence,
// frames, cameras, sources, command, time).
#pragma once

#include <nlohmann/json.hpp>

#include <algorithm>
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

// What a run adds to a map's provenance.
struct MapInput {
  std::string sequence;                  // folder as given
  std::vector<std::pair<int, int>> jobs;  // (camera, frame) fused, in order
  std::string depth, labels;             // sources
};

// The metadata JSON of a map written now: the fusion settings, and `previous`'s provenance (the
// metadata of a map continued with --map-in, "" for none) followed by this run's entry.
inline std::string MapMetadata(const TsdfMap& map, const IntegratorOptions& io, const MapInput& in,
                               const std::string& previous = "", double mesh_min_weight = -1) {
  nlohmann::json j;
  j["format"] = "geosem-map-metadata";
  j["version"] = 1;
  j["voxel_size_m"] = map.voxel_size();
  j["truncation_m"] = io.TruncationFor(map.voxel_size());
  j["range_m"] = {io.min_range, io.max_range};
  j["weighting"] = io.weighting == DepthWeighting::kConstant ? "constant" : "inverse-square";
  j["weight_ref_depth_m"] = io.weight_ref_depth;
  j["max_weight"] = io.max_weight;
  j["semantic_fusion"] = SemanticFusionName(map.semantic_fusion());
  nlohmann::json classes = nlohmann::json::array();
  for (uint8_t id : map.class_ids()) classes.push_back({{"id", id}, {"name", ClassTable::Name(id)}});
  j["classes"] = classes;
  j["evidence_filter"] = "none: the map as fused (meshes apply --min-weight when extracted)";
  if (mesh_min_weight >= 0) j["mesh_min_weight"] = mesh_min_weight;  // what the run's mesh.ply used
  nlohmann::json prov = nlohmann::json::array();
  if (!previous.empty()) {
    const nlohmann::json p = nlohmann::json::parse(previous, nullptr, false);
    if (p.is_object() && p.contains("provenance") && p["provenance"].is_array()) prov = p["provenance"];
  }
  nlohmann::json e;
  e["sequence"] = in.sequence;
  e["sequence_resolved"] = ResolvePath(in.sequence);
  std::vector<int> frames, cams;
  for (const auto& [c, f] : in.jobs) {
    if (std::find(frames.begin(), frames.end(), f) == frames.end()) frames.push_back(f);
    if (std::find(cams.begin(), cams.end(), c) == cams.end()) cams.push_back(c);
  }
  e["frames"] = frames;
  e["cameras"] = cams;
  e["inputs"] = in.jobs.size();
  e["depth"] = in.depth;
  e["labels"] = in.labels;
  e["command"] = CurrentRunInfo().command_line;
  e["geosem_version"] = CurrentRunInfo().version;
  e["finished"] = UtcNowIso8601();
  prov.push_back(e);
  j["provenance"] = prov;
  return j.dump(1);
}

}  // namespace geosem::cli
