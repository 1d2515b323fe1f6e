#include "geosem/pipeline/map_file.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <sstream>

#include "geosem/core/class_table.h"
#include "geosem/core/error.h"
#include "geosem/core/output_guard.h"
#include "geosem/core/timing.h"

namespace geosem::pipeline {

std::string MapMetadata(const TsdfMap& map, const IntegratorOptions& io, const MapInput& in,
                        const std::string& previous, double mesh_min_weight) {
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
  e["sequence_resolved"] = in.sequence.empty() ? std::string() : ResolvePath(in.sequence);
  std::vector<int> frames, cams;
  for (const auto& [c, f] : in.jobs) {
    if (std::find(frames.begin(), frames.end(), f) == frames.end()) frames.push_back(f);
    if (std::find(cams.begin(), cams.end(), c) == cams.end()) cams.push_back(c);
  }
  e["frames"] = frames;
  e["cameras"] = cams;
  e["inputs"] = in.jobs.empty() ? in.inputs : in.jobs.size();
  e["depth"] = in.depth;
  e["labels"] = in.labels;
  e["uncertainty_weighting"] = UncertaintyWeightingName(in.uncertainty.mode);
  if (in.uncertainty.NeedsDepthSigma()) e["sigma_ref_m"] = in.uncertainty.sigma_ref;
  if (in.uncertainty.NeedsStereo()) e["stereo_distance_ref_px"] = in.uncertainty.stereo_distance_ref;
  e["command"] = in.command;
  e["geosem_version"] = in.version;
  e["finished"] = UtcNowIso8601();
  prov.push_back(e);
  j["provenance"] = prov;
  return j.dump(1);
}

MapFusionSettings ReadMapFusionSettings(const std::string& metadata, const std::string& where) {
  MapFusionSettings s;
  const nlohmann::json meta = nlohmann::json::parse(metadata, nullptr, false);
  if (!meta.is_object()) return s;
  try {
    if (meta.contains("truncation_m")) s.truncation_m = meta["truncation_m"].get<double>();
    if (meta.contains("range_m") && meta["range_m"].size() == 2)
      s.range_m = std::make_pair(meta["range_m"][0].get<double>(), meta["range_m"][1].get<double>());
    if (meta.contains("weighting")) {
      const std::string w = meta["weighting"].get<std::string>();
      GEOSEM_CHECK(w == "constant" || w == "inverse-square", where, ": map metadata: weighting '", w,
                   "' is neither constant nor inverse-square");
      s.weighting = w == "constant" ? DepthWeighting::kConstant : DepthWeighting::kInverseSquare;
    }
    if (meta.contains("weight_ref_depth_m")) s.weight_ref_depth_m = meta["weight_ref_depth_m"].get<double>();
    if (meta.contains("max_weight")) s.max_weight = meta["max_weight"].get<double>();
  } catch (const nlohmann::json::exception& e) {
    Fail(where, ": map metadata: ", e.what());
  }
  return s;
}

void ApplyMapSettings(const TsdfMap& map, const std::string& metadata, const std::string& where,
                      const GivenFusionSettings& given, SemanticMapperOptions* o) {
  const MapFusionSettings m = ReadMapFusionSettings(metadata, where);
  auto differs = [&](const char* flag, const std::string& mine, const std::string& maps) {
    Fail(where, ": the map was fused with ", flag, " ", maps, ", this run gives ", mine,
         ": a map continues with its own settings (leave ", flag, " out)");
  };
  auto num = [](double v) {
    std::ostringstream os;
    os << v;
    return os.str();
  };
  auto weighting = [](DepthWeighting w) { return w == DepthWeighting::kConstant ? "constant" : "inverse-square"; };
  IntegratorOptions& io = o->integrate;
  if (given.voxel && o->map.voxel_size != map.voxel_size()) differs("--voxel", num(o->map.voxel_size), num(map.voxel_size()));
  o->map.voxel_size = map.voxel_size();
  if (!given.semantic_fusion) o->map.semantic_fusion = map.semantic_fusion();
  if (m.truncation_m) {
    const double mine = io.TruncationFor(o->map.voxel_size);
    if (given.trunc && std::abs(mine - *m.truncation_m) > 1e-12) differs("--trunc", num(mine), num(*m.truncation_m));
    io.truncation = *m.truncation_m;
  }
  if (m.range_m) {
    const auto [r0, r1] = *m.range_m;
    if (given.range && (io.min_range != r0 || io.max_range != r1))
      differs("--range", num(io.min_range) + "," + num(io.max_range), num(r0) + "," + num(r1));
    io.min_range = r0;
    io.max_range = r1;
  }
  if (m.weighting) {
    if (given.weighting && *m.weighting != io.weighting) differs("--weighting", weighting(io.weighting), weighting(*m.weighting));
    io.weighting = *m.weighting;
  }
  if (m.weight_ref_depth_m) {
    if (given.ref_depth && *m.weight_ref_depth_m != io.weight_ref_depth)
      differs("--weight-ref-depth", num(io.weight_ref_depth), num(*m.weight_ref_depth_m));
    io.weight_ref_depth = *m.weight_ref_depth_m;
  }
  if (m.max_weight) {
    if (given.max_weight && *m.max_weight != io.max_weight) differs("--max-weight", num(io.max_weight), num(*m.max_weight));
    io.max_weight = *m.max_weight;
  }
}

}  // namespace geosem::pipeline
