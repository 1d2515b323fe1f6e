// geosem map info|mesh|merge|raster (and, in cmd_map_distance.cc, query|esdf): what a saved map (a run's map.gstsdf) answers without
// re-running anything (maptools/map_tools.h; the map file: map/map_io.h, apps/geosem/map_outputs.h).
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "cli_util.h"
#include "command.h"
#include "map_cli.h"
#include "map_outputs.h"
#include "geosem/core/class_table.h"
#include "geosem/core/error.h"
#include "geosem/core/fs.h"
#include "geosem/core/output_guard.h"
#include "geosem/core/timing.h"
#include "geosem/io/png.h"
#include "geosem/map/map_io.h"
#include "geosem/maptools/map_tools.h"
#include "geosem/mesh/mesher.h"

namespace {

using namespace geosem;
using nlohmann::json;
using cli::DefaultMinWeight;
using cli::ParseClasses;
using cli::ParseMeta;
using cli::WorldFilePath;

// ---- map info
struct InfoArgs {
  std::string map;
  bool json_out = false;
};

int RunInfo(const InfoArgs& a) {
  std::string meta_text;
  const TsdfMap map = LoadMap(a.map, &meta_text);
  const maptools::MapSummary s = maptools::SummarizeMap(map);
  const json meta = ParseMeta(meta_text);
  json j;
  j["map"] = a.map;
  j["voxel_size_m"] = map.voxel_size();
  j["blocks"] = s.blocks;
  j["voxels_allocated"] = s.voxels_allocated;
  j["voxels_observed"] = s.voxels_observed;
  j["memory_bytes"] = s.memory_bytes;
  j["bytes_per_voxel"] = s.bytes_per_voxel;
  j["bounds_m"] = {{"min", {s.min.x(), s.min.y(), s.min.z()}}, {"max", {s.max.x(), s.max.y(), s.max.z()}}};
  json classes = json::array();
  for (size_t c = 0; c < s.class_ids.size(); ++c)
    classes.push_back({{"id", s.class_ids[c]}, {"name", ClassTable::Name(s.class_ids[c])}, {"voxels", s.class_voxels[c]}});
  j["classes"] = classes;
  j["voxels_without_class"] = s.voxels_without_class;
  j["semantic_fusion"] = SemanticFusionName(map.semantic_fusion());
  j["evidence_views"] = map.options().evidence_views;  // the evidence filter's view rule (0 = off)
  j["evidence_views_bonus"] = map.options().evidence_views_bonus;
  char crc[16];
  std::snprintf(crc, sizeof crc, "%08x", s.voxel_data_crc32);
  j["voxel_data_crc32"] = crc;
  for (const char* k : {"truncation_m", "range_m", "weighting", "weight_ref_depth_m", "max_weight", "mesh_min_weight"})
    if (meta.contains(k)) j[k] = meta[k];
  j["provenance"] = meta.contains("provenance") ? meta["provenance"] : json::array();
  if (a.json_out) {
    std::printf("%s\n", j.dump(2).c_str());
    return 0;
  }
  std::printf("%s: voxel %.3f m, %zu blocks, %zu voxels observed of %zu allocated, %.1f MB (%zu B/voxel)\n",
              a.map.c_str(), map.voxel_size(), s.blocks, s.voxels_observed, s.voxels_allocated, s.memory_bytes / 1e6,
              s.bytes_per_voxel);
  std::printf("bounds: (%.2f, %.2f, %.2f) .. (%.2f, %.2f, %.2f) m\n", s.min.x(), s.min.y(), s.min.z(), s.max.x(),
              s.max.y(), s.max.z());
  std::printf("classes (observed voxels):");
  for (size_t c = 0; c < s.class_ids.size(); ++c)
    std::printf(" %s %zu%s", ClassTable::Name(s.class_ids[c]), s.class_voxels[c], c + 1 < s.class_ids.size() ? "," : "");
  std::printf("; no class %zu\n", s.voxels_without_class);
  if (meta.contains("truncation_m"))
    std::printf("fused with: truncation %.3f m, range %s m, %s weighting, cap %g observations, %s class fusion\n",
                meta["truncation_m"].get<double>(), meta.value("range_m", json::array()).dump().c_str(),
                meta.value("weighting", "?").c_str(), meta.value("max_weight", 0.0),
                SemanticFusionName(map.semantic_fusion()));
  if (map.options().evidence_views > 0)
    std::printf("evidence filter: weight >= the threshold, or weight + %g >= it in voxels seen in %d frames or more\n",
                map.options().evidence_views_bonus, map.options().evidence_views);
  else
    std::printf("evidence filter: weight >= the threshold (no view rule)\n");
  const json prov = j["provenance"];
  std::printf("provenance: %zu run(s)%s\n", prov.size(), prov.empty() ? " (a map without metadata: format 1)" : "");
  for (const auto& e : prov)
    std::printf("  %s: %zu inputs of rig positions %s, cameras %s, depth %s, labels %s, %s\n",
                e.value("sequence", "?").c_str(), e.value("inputs", size_t(0)), e.value("frames", json::array()).dump().c_str(),
                e.value("cameras", json::array()).dump().c_str(), e.value("depth", "?").c_str(),
                e.value("labels", "?").c_str(), e.value("finished", "?").c_str());
  std::printf("voxel data CRC-32 %s\n", crc);
  return 0;
}

// ---- map mesh
struct MeshArgs {
  std::string map, out, classes;
  double min_weight = -1;  // -1: what the run's mesh used (metadata), else 4
};

int RunMesh(const MeshArgs& a) {
  {
    OutputGuard guard;
    guard.InputFile(a.map, "--map");
    guard.OutputFile(a.out, "--out");
    guard.Check();
  }
  std::string meta_text;
  const TsdfMap map = LoadMap(a.map, &meta_text);
  const double w = a.min_weight >= 0 ? a.min_weight : DefaultMinWeight(ParseMeta(meta_text));
  GEOSEM_CHECK(std::isfinite(w), "--min-weight must be >= 0 observations, got ", w);
  const std::vector<uint8_t> classes = a.classes.empty() ? std::vector<uint8_t>() : ParseClasses(a.classes, map, a.map);
  Stopwatch sw;
  const TriangleMesh mesh = maptools::MeshMap(map, w, MeshOptions{}, classes);
  GEOSEM_CHECK(mesh.num_faces() > 0, a.map, ": no surface at --min-weight ", w,
               classes.empty() ? "" : " of the classes given", ": lower --min-weight");
  WriteLabelledMeshPly(a.out, mesh);
  std::printf("map mesh: %zu vertices, %zu faces at --min-weight %g%s in %.0f ms -> %s\n", mesh.num_vertices(),
              mesh.num_faces(), w, a.classes.empty() ? "" : (" (classes " + a.classes + ")").c_str(), sw.ElapsedMs(),
              a.out.c_str());
  return 0;
}

// The gardens (3DRMS scene numbers, from `<env>_<NNNN>` sequence names) a map's provenance names:
// maps of different gardens are in different world frames.
std::vector<std::string> Gardens(const json& meta) {
  std::vector<std::string> out;
  for (const auto& e : meta.value("provenance", json::array())) {
    std::string name = e.value("sequence_resolved", e.value("sequence", ""));
    while (!name.empty() && name.back() == '/') name.pop_back();
    name = name.substr(name.find_last_of('/') + 1);
    const size_t us = name.rfind('_');
    if (us == std::string::npos || us + 1 >= name.size()) continue;
    const std::string scene = name.substr(us + 1);
    if (scene.find_first_not_of("0123456789") != std::string::npos) continue;
    if (std::find(out.begin(), out.end(), scene) == out.end()) out.push_back(scene);
  }
  return out;
}

// ---- map merge
struct MergeArgs {
  std::vector<std::string> maps;
  std::string out;
};

int RunMerge(const MergeArgs& a) {
  GEOSEM_CHECK(a.maps.size() >= 2, "--map: give at least two maps to merge, got ", a.maps.size());
  {
    OutputGuard guard;
    for (const auto& m : a.maps) guard.InputFile(m, "--map");
    guard.OutputFile(a.out, "--out");
    guard.Check();
  }
  std::string meta0_text;
  TsdfMap merged = LoadMap(a.maps[0], &meta0_text);
  json meta0 = ParseMeta(meta0_text);
  const double max_weight = meta0.value("max_weight", 256.0);
  json prov = meta0.value("provenance", json::array());
  for (size_t i = 1; i < a.maps.size(); ++i) {
    std::string text;
    const TsdfMap m = LoadMap(a.maps[i], &text);
    const json meta = ParseMeta(text);
    GEOSEM_CHECK(m.voxel_size() == merged.voxel_size(), a.maps[i], ": voxel size ", m.voxel_size(), " m, the first map's is ",
                 merged.voxel_size(), " m: maps of different voxel sizes cannot be merged");
    // One world frame, one set of fusion settings: what a map records must agree.
    for (const char* k : {"truncation_m", "range_m", "weighting", "max_weight"})
      if (meta0.contains(k) && meta.contains(k) && meta0[k] != meta[k])
        Fail(a.maps[i], ": fused with ", k, " ", meta[k].dump(), ", ", a.maps[0], " with ", meta0[k].dump(),
             ": maps fused with other settings are not merged");
    for (const auto& g : Gardens(meta))
      for (const auto& g0 : Gardens(meta0))
        GEOSEM_CHECK(g == g0, a.maps[i], ": a map of garden ", g, ", ", a.maps[0], " is of garden ", g0,
                     ": different gardens are different world frames; maps are merged only within one garden");
    maptools::MergeInto(&merged, m, max_weight, a.maps[i]);
    for (const auto& e : meta.value("provenance", json::array())) prov.push_back(e);
  }
  meta0["provenance"] = prov;
  meta0["merged_from"] = a.maps;
  SaveMap(a.out, merged, meta0.dump(1));
  std::printf("map merge: %zu maps -> %s (%d blocks, %zu voxels observed)\n", a.maps.size(), a.out.c_str(),
              merged.num_blocks(), merged.num_voxels_observed());
  return 0;
}

// ---- map raster
struct RasterArgs {
  std::string map, out;
  double resolution = 0.05;
  double min_weight = -1;
};

int RunRaster(const RasterArgs& a) {
  const std::string world = WorldFilePath(a.out);
  {
    OutputGuard guard;
    guard.InputFile(a.map, "--map");
    guard.OutputFile(a.out, "--out");
    guard.OutputFile(world, "--out's world file");
    guard.Check();
  }
  std::string meta_text;
  const TsdfMap map = LoadMap(a.map, &meta_text);
  const double w = a.min_weight >= 0 ? a.min_weight : DefaultMinWeight(ParseMeta(meta_text));
  const TriangleMesh mesh = maptools::MeshMap(map, w);
  GEOSEM_CHECK(mesh.num_vertices() > 0, a.map, ": no surface at --min-weight ", w);
  const maptools::ClassRaster r = maptools::RasterizeTopDown(mesh, a.resolution);
  std::vector<size_t> cells(256, 0);
  for (size_t c = 0; c < r.labels.size(); ++c)
    if (!std::isnan(r.heights[c])) ++cells[r.labels[c]];
  io::WritePngRgb(a.out, maptools::RasterImage(r));
  json j;
  j["image"] = a.out;
  j["map"] = a.map;
  j["resolution_m"] = r.resolution;
  j["width"] = r.width;
  j["height"] = r.height;
  j["origin_m"] = {r.origin_x, r.origin_y};
  j["convention"] =
      "pixel (col, row) covers world x in [origin_x + col * resolution, + resolution), y in [origin_y + (height - 1 - "
      "row) * resolution, + resolution); row 0 is the largest y (north up); each pixel has the class colour of the "
      "highest mesh vertex in the cell, black = no surface";
  json cls = json::array();
  for (int id = 0; id < 256; ++id)
    if (cells[id] > 0) cls.push_back({{"id", id}, {"name", ClassTable::Name(static_cast<uint8_t>(id))}, {"cells", cells[id]}});
  j["classes"] = cls;
  j["min_weight"] = w;
  const std::string text = j.dump(2) + "\n";
  WriteFileAtomic(world, text.data(), text.size());
  std::printf("map raster: %dx%d cells of %.3f m -> %s (+ %s)\n", r.width, r.height, r.resolution, a.out.c_str(),
              world.c_str());
  return 0;
}

geosem::cli::Registrar r_info({"map info", "What a saved map holds: size, bounds, classes, how and from what it was made",
                               [](CLI::App& app) -> geosem::cli::RunFn {
                                 auto a = std::make_shared<InfoArgs>();
                                 app.add_option("--map", a->map, "Map file (a run's map.gstsdf)")->required();
                                 app.add_flag("--json", a->json_out, "Print JSON");
                                 return [a] { return RunInfo(*a); };
                               }});
geosem::cli::Registrar r_mesh({"map mesh", "Re-extract the labelled mesh of a saved map (another evidence threshold, some classes)",
                               [](CLI::App& app) -> geosem::cli::RunFn {
                                 auto a = std::make_shared<MeshArgs>();
                                 app.add_option("--map", a->map, "Map file")->required();
                                 app.add_option("--out", a->out, "Mesh PLY (class colours + vertex label)")->required();
                                 app.add_option("--min-weight", a->min_weight,
                                                "Evidence filter in observations (default: what the run's mesh used)");
                                 app.add_option("--class", a->classes, "Only these classes, e.g. Hedge,Topiary");
                                 return [a] { return RunMesh(*a); };
                               }});
geosem::cli::Registrar r_merge({"map merge", "Fuse maps of one garden (same world frame and settings) into one",
                                [](CLI::App& app) -> geosem::cli::RunFn {
                                  auto a = std::make_shared<MergeArgs>();
                                  app.add_option("--map", a->maps, "Map files (give --map twice or more)")->required();
                                  app.add_option("--out", a->out, "Merged map file")->required();
                                  return [a] { return RunMerge(*a); };
                                }});
geosem::cli::Registrar r_raster({"map raster", "Top-down class map of a saved map (PNG + JSON world file)",
                                 [](CLI::App& app) -> geosem::cli::RunFn {
                                   auto a = std::make_shared<RasterArgs>();
                                   app.add_option("--map", a->map, "Map file")->required();
                                   app.add_option("--out", a->out, "PNG (the world file is <out>.json)")->required();
                                   app.add_option("--resolution", a->resolution, "Cell size in metres")->capture_default_str();
                                   app.add_option("--min-weight", a->min_weight,
                                                  "Evidence filter in observations (default: what the run's mesh used)");
                                   return [a] { return RunRaster(*a); };
                                 }});
}  // namespace
