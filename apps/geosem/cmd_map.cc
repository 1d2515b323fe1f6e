// geosem map info|mesh|merge|raster|query: what a saved map (a run's map.gstsdf) answers without
// re-running anything (maptools/map_tools.h; the map file: map/map_io.h, apps/geosem/map_outputs.h).
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "cli_util.h"
#include "command.h"
#include "map_outputs.h"
#include "geosem/core/class_table.h"
#include "geosem/core/error.h"
#include "geosem/core/fs.h"
#include "geosem/core/output_guard.h"
#include "geosem/core/timing.h"
#include "geosem/eval/point_index.h"
#include "geosem/io/npy.h"
#include "geosem/io/png.h"
#include "geosem/map/map_io.h"
#include "geosem/maptools/esdf.h"
#include "geosem/maptools/map_tools.h"
#include "geosem/mesh/mesher.h"

namespace {

using namespace geosem;
using nlohmann::json;

json ParseMeta(const std::string& text) {
  const json j = json::parse(text, nullptr, false);
  return j.is_object() ? j : json::object();
}

// Class names (comma-separated, case-insensitive) -> ids, each in the map's class table.
std::vector<uint8_t> ParseClasses(const std::string& s, const TsdfMap& map, const std::string& path) {
  std::vector<uint8_t> out;
  std::stringstream ss(s);
  std::string name;
  while (std::getline(ss, name, ',')) {
    GEOSEM_CHECK(!name.empty(), "--class '", s, "': an empty class name");
    uint8_t id = 0;
    try {
      id = ClassTable::IdFromName(name);
    } catch (const Error& e) {
      Fail("--class '", name, "': ", e.what());
    }
    std::string known;
    for (uint8_t k : map.class_ids()) known += (known.empty() ? "" : ", ") + std::string(ClassTable::Name(k));
    GEOSEM_CHECK(std::find(map.class_ids().begin(), map.class_ids().end(), id) != map.class_ids().end(), "--class '",
                 name, "': not a class of the map ", path, " (its classes: ", known, ")");
    out.push_back(id);
  }
  GEOSEM_CHECK(!out.empty(), "--class is empty");
  return out;
}

// The JSON world file beside a PNG: top.png -> top.json.
std::string WorldFilePath(const std::string& png) {
  return png.size() > 4 && png.substr(png.size() - 4) == ".png" ? png.substr(0, png.size() - 4) + ".json"
                                                                : png + ".json";
}

double DefaultMinWeight(const json& meta) {
  return meta.contains("mesh_min_weight") && meta["mesh_min_weight"].is_number() ? meta["mesh_min_weight"].get<double>()
                                                                                  : 4.0;
}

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

// ---- map query
struct QueryArgs {
  std::string map, points, out, cls;
  double max_distance = 2.0;
  double min_weight = -1;
  std::string method = "esdf";
  int connectivity = 26;
};

int RunQuery(const QueryArgs& a) {
  {
    OutputGuard guard;
    guard.InputFile(a.map, "--map");
    guard.InputFile(a.points, "--points");
    guard.OutputFile(a.out, "--out");
    guard.Check();
  }
  RequireRegularFile(a.points, "points file");
  std::string meta_text;
  const TsdfMap map = LoadMap(a.map, &meta_text);
  uint8_t class_id = 0;
  if (!a.cls.empty()) {
    const std::vector<uint8_t> ids = ParseClasses(a.cls, map, a.map);
    GEOSEM_CHECK(ids.size() == 1, "--class takes one class name, got '", a.cls, "'");
    class_id = ids[0];
  }
  // The points: x,y,z per line; a first line that is not numbers is a header.
  std::vector<Eigen::Vector3d> pts;
  {
    std::ifstream in(a.points);
    std::string line;
    int n = 0;
    while (std::getline(in, line)) {
      ++n;
      if (!line.empty() && line.back() == '\r') line.pop_back();
      if (line.find_first_not_of(" \t") == std::string::npos) continue;
      double v[3];
      int k = 0;
      bool ok = true;
      std::stringstream ss(line);
      std::string tok;
      while (std::getline(ss, tok, ',')) {
        size_t pos = 0;
        try {
          if (k < 3) v[k] = std::stod(tok, &pos);
        } catch (const std::exception&) {
          ok = false;
        }
        ok = ok && k < 3 && tok.find_first_not_of(" \t", pos) == std::string::npos && std::isfinite(v[k]);
        ++k;
      }
      ok = ok && k == 3;
      if (!ok && n == 1 && pts.empty()) continue;  // header
      GEOSEM_CHECK(ok, a.points, ":", n, ": expected three finite numbers x,y,z, got '", line, "'");
      pts.emplace_back(v[0], v[1], v[2]);
    }
  }
  GEOSEM_CHECK(!pts.empty(), a.points, ": no query points");
  const double w = a.min_weight >= 0 ? a.min_weight : DefaultMinWeight(ParseMeta(meta_text));
  Stopwatch sw;
  const TriangleMesh mesh = maptools::MeshMap(map, w);
  const maptools::DistanceMethod method =
      a.method == "exact" ? maptools::DistanceMethod::kExact : maptools::DistanceMethod::kEsdf;
  const maptools::DistanceField field(map, mesh, a.max_distance,
                                      class_id != 0 ? std::vector<uint8_t>{class_id} : std::vector<uint8_t>{}, method,
                                      a.connectivity);
  const double build_ms = sw.ElapsedMs();
  std::ostringstream os;
  os << "x,y,z,distance_m,nearest_class,class_distance_m,distance_known,class_distance_known\n";
  char buf[256];
  Stopwatch qw;
  size_t known = 0;
  for (const auto& p : pts) {
    const auto r = field.Nearest(p);
    known += r.known;
    std::snprintf(buf, sizeof buf, "%.6g,%.6g,%.6g,%.6f,%s,", p.x(), p.y(), p.z(), r.distance,
                  r.known ? ClassTable::Name(r.nearest_class) : "unknown");
    os << buf;
    if (class_id != 0) {
      const auto rc = field.NearestOfClass(p, class_id);
      std::snprintf(buf, sizeof buf, "%.6f,%d,%d\n", rc.distance, r.known ? 1 : 0, rc.known ? 1 : 0);
    } else {
      std::snprintf(buf, sizeof buf, ",%d,\n", r.known ? 1 : 0);
    }
    os << buf;
  }
  const std::string text = os.str();
  WriteFileAtomic(a.out, text.data(), text.size());
  std::printf("map query: %zu points (%zu within %.2f m of a surface), %s field built in %.0f ms, queries %.1f us each -> %s\n",
              pts.size(), known, a.max_distance, maptools::DistanceMethodName(method), build_ms,
              qw.ElapsedMs() * 1000.0 / pts.size(), a.out.c_str());
  return 0;
}


// ---- map esdf
struct EsdfArgs {
  std::string map, cls, out, json_out, occupancy, sample;
  double max_distance = 1.0;
  double min_weight = -1;
  double z = std::numeric_limits<double>::quiet_NaN();
  bool compare_exact = false;
  int connectivity = 26;
};

int RunEsdf(const EsdfArgs& a) {
  const std::string world = a.out.empty() ? "" : WorldFilePath(a.out);
  {
    OutputGuard guard;
    guard.InputFile(a.map, "--map");
    if (!a.out.empty()) guard.OutputFile(a.out, "--out"), guard.OutputFile(world, "--out's world file");
    if (!a.json_out.empty()) guard.OutputFile(a.json_out, "--json");
    if (!a.occupancy.empty()) guard.OutputFile(a.occupancy, "--export-occupancy");
    if (!a.sample.empty()) guard.OutputFile(a.sample, "--export-sample");
    guard.Check();
  }
  std::string meta_text;
  const TsdfMap map = LoadMap(a.map, &meta_text);
  uint8_t class_id = 0;
  if (!a.cls.empty()) {
    const std::vector<uint8_t> ids = ParseClasses(a.cls, map, a.map);
    GEOSEM_CHECK(ids.size() == 1, "--class takes one class name, got '", a.cls, "'");
    class_id = ids[0];
  }
  const double w = a.min_weight >= 0 ? a.min_weight : DefaultMinWeight(ParseMeta(meta_text));
  const TriangleMesh mesh = maptools::MeshMap(map, w);
  std::vector<Eigen::Vector3f> sites;
  std::vector<uint8_t> labels;
  for (size_t i = 0; i < mesh.num_vertices(); ++i) {
    const uint8_t l = mesh.vertex_labels.empty() ? 0 : mesh.vertex_labels[i];
    if (class_id == 0 || l == class_id) sites.push_back(mesh.vertices[i]), labels.push_back(l);
  }
  const std::string what = class_id ? ClassTable::Name(class_id) : "any class";
  GEOSEM_CHECK(!sites.empty(), a.map, ": no surface of ", what, " at --min-weight ", w);
  const maptools::Esdf field(sites, labels, map.voxel_size(), a.max_distance, a.connectivity);
  const Eigen::Vector3i dims = field.max_voxel() - field.min_voxel() + Eigen::Vector3i::Ones();
  json j;
  j["map"] = a.map;
  j["class"] = what;
  j["voxel_size_m"] = map.voxel_size();
  j["max_distance_m"] = a.max_distance;
  j["connectivity"] = a.connectivity;
  j["min_weight"] = w;
  j["sites"] = sites.size();
  j["blocks"] = field.num_blocks();
  j["voxels"] = field.num_voxels();
  j["memory_bytes"] = field.memory_bytes();
  j["build_ms"] = field.build_ms();
  j["relaxations"] = field.relaxations();
  j["extent_voxels"] = {dims.x(), dims.y(), dims.z()};
  j["origin_voxel"] = {field.min_voxel().x(), field.min_voxel().y(), field.min_voxel().z()};
  std::printf("map esdf: %s, %zu surface points, %zu voxels within %.2f m in %zu blocks (%.1f MB), built in %.0f ms "
              "(%.1f M voxels/s)\n",
              what.c_str(), sites.size(), field.num_voxels(), a.max_distance, field.num_blocks(),
              field.memory_bytes() / 1e6, field.build_ms(), field.num_voxels() / std::max(1e-3, field.build_ms()) / 1e3);
  if (a.compare_exact) {
    // The reference: a k-d tree over the same sites, queried at (up to 2 M of) the field's voxel
    // centres; the same voxels' ESDF distances against it.
    Stopwatch kb;
    const eval::PointIndex index(sites);
    const double kd_build_ms = kb.ElapsedMs();
    std::vector<Eigen::Vector3i> voxels;
    voxels.reserve(field.num_voxels());
    field.ForEachVoxel([&](const Eigen::Vector3i& v, int32_t) { voxels.push_back(v); });
    std::mt19937 rng(1);
    if (voxels.size() > 2000000) {
      std::shuffle(voxels.begin(), voxels.end(), rng);
      voxels.resize(2000000);
    }
    const float h = static_cast<float>(map.voxel_size());
    std::vector<float> ref(voxels.size());
    Stopwatch kq;
    for (size_t i = 0; i < voxels.size(); ++i) ref[i] = index.Nearest(voxels[i].cast<float>() * h).distance;
    const double kd_query_ms = kq.ElapsedMs();
    size_t equal = 0, within_tenth = 0, within_voxel = 0, compared = 0;
    double worst = 0;
    for (size_t i = 0; i < voxels.size(); ++i) {
      if (ref[i] > a.max_distance) continue;
      const double e = field.VoxelDistance(voxels[i]) - ref[i];
      ++compared;
      equal += e <= 1e-5;
      within_tenth += e <= 0.1 * h;
      within_voxel += e <= h;
      worst = std::max(worst, e);
    }
    const double per_query_us = kd_query_ms * 1000.0 / std::max<size_t>(1, voxels.size());
    const double kd_all_ms = kd_build_ms + per_query_us * field.num_voxels() / 1000.0;
    j["exact"] = {{"kd_build_ms", kd_build_ms},
                  {"kd_query_us", per_query_us},
                  {"kd_all_voxels_ms", kd_all_ms},
                  {"voxels_compared", compared},
                  {"fraction_equal", compared ? double(equal) / compared : 0.0},
                  {"fraction_within_tenth_voxel", compared ? double(within_tenth) / compared : 0.0},
                  {"fraction_within_voxel", compared ? double(within_voxel) / compared : 0.0},
                  {"worst_voxels", worst / h}};
    std::printf("  against a k-d tree over the same points at %zu voxel centres: %.2f %% equal, %.3f %% within 0.1 voxel, "
                "%.3f %% within a voxel, worst %.3f voxel; the k-d tree: %.0f ms to build, %.2f us per query, %.0f ms "
                "for all %zu voxels (x%.1f the ESDF)\n",
                compared, 100.0 * equal / std::max<size_t>(1, compared),
                100.0 * within_tenth / std::max<size_t>(1, compared), 100.0 * within_voxel / std::max<size_t>(1, compared),
                worst / h, kd_build_ms, per_query_us, kd_all_ms, field.num_voxels(),
                kd_all_ms / std::max(1e-3, field.build_ms()));
  }
  if (!a.out.empty()) {
    double z = a.z;
    if (!std::isfinite(z)) {  // default: half a metre above the lowest surface point
      float lo = sites[0].z();
      for (const auto& s : sites) lo = std::min(lo, s.z());
      z = lo + 0.5;
    }
    double ox = 0, oy = 0;
    const ImageRgb img = maptools::EsdfSliceImage(field, z, &ox, &oy);
    io::WritePngRgb(a.out, img);
    json wj;
    wj["image"] = a.out;
    wj["map"] = a.map;
    wj["class"] = what;
    wj["z_m"] = z;
    wj["resolution_m"] = map.voxel_size();
    wj["width"] = img.width();
    wj["height"] = img.height();
    wj["origin_m"] = {ox, oy};
    wj["max_distance_m"] = a.max_distance;
    wj["convention"] =
        "pixel (col, row) is the voxel column centred at world x = origin_x + col * resolution, y = origin_y + "
        "(height - 1 - row) * resolution, at height z; colour: the class of the nearest surface, from full colour at "
        "the surface to dark at max_distance; black: farther than max_distance";
    const std::string text = wj.dump(2) + "\n";
    WriteFileAtomic(world, text.data(), text.size());
    std::printf("  slice at z = %.2f m: %dx%d pixels -> %s (+ %s)\n", z, img.width(), img.height(), a.out.c_str(),
                world.c_str());
  }
  if (!a.occupancy.empty()) {
    Eigen::Vector3i lo, d;
    const std::vector<uint8_t> occ = maptools::SiteOccupancy(field, &lo, &d);
    io::WriteNpy(a.occupancy, occ.data(), occ.size(), "|u1",
                 {static_cast<size_t>(d.z()), static_cast<size_t>(d.y()), static_cast<size_t>(d.x())});
    std::printf("  occupancy grid %dx%dx%d (%.0f M voxels) -> %s\n", d.x(), d.y(), d.z(), occ.size() / 1e6,
                a.occupancy.c_str());
  }
  if (!a.sample.empty()) {
    // Random voxels of the extent with the field's distance there (voxels, -1 where unknown), for
    // comparing with a dense transform of the occupancy grid.
    std::mt19937 rng(2);
    std::ostringstream os;
    os << "k,j,i,esdf_voxels\n";
    for (int n = 0; n < 100000; ++n) {
      const Eigen::Vector3i q(std::uniform_int_distribution<int>(0, dims.x() - 1)(rng),
                              std::uniform_int_distribution<int>(0, dims.y() - 1)(rng),
                              std::uniform_int_distribution<int>(0, dims.z() - 1)(rng));
      const float d = field.VoxelDistance(q + field.min_voxel());
      os << q.z() << "," << q.y() << "," << q.x() << "," << (std::isfinite(d) ? d / map.voxel_size() : -1.0) << "\n";
    }
    const std::string text = os.str();
    WriteFileAtomic(a.sample, text.data(), text.size());
  }
  if (!a.json_out.empty()) {
    const std::string text = j.dump(2) + "\n";
    WriteFileAtomic(a.json_out, text.data(), text.size());
  }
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
geosem::cli::Registrar r_query(
    {"map query", "Distance to the nearest surface (and of one class) for query points",
     [](CLI::App& app) -> geosem::cli::RunFn {
       auto a = std::make_shared<QueryArgs>();
       app.add_option("--map", a->map, "Map file")->required();
       app.add_option("--points", a->points, "CSV of query points x,y,z (metres, world frame; header optional)")->required();
       app.add_option("--out", a->out, "CSV: x,y,z,distance_m,nearest_class,class_distance_m,...")->required();
       app.add_option("--class", a->cls, "Also the distance to the nearest surface of this class, e.g. Hedge");
       app.add_option("--max-distance", a->max_distance, "Distances beyond this are reported as this, unknown (m)")
           ->capture_default_str();
       app.add_option("--min-weight", a->min_weight, "Evidence filter in observations (default: what the run's mesh used)");
       app.add_option("--method", a->method,
                      "esdf: a Euclidean distance field on the map's voxel grid (built once, within one voxel); "
                      "exact: k-d trees over the mesh vertices (the reference)")
           ->check(CLI::IsMember({"esdf", "exact"}))
           ->capture_default_str();
       app.add_option("--connectivity", a->connectivity, "Neighbours a surface point spreads to while the field is built: 26, or 6 (1.7x faster, "
                      "distances at voxel centres up to 0.3 voxel long instead of 0.14)")
           ->check(CLI::IsMember({6, 18, 26}))
           ->capture_default_str();
       return [a] { return RunQuery(*a); };
     }});
geosem::cli::Registrar r_esdf(
    {"map esdf", "A Euclidean distance field of a saved map, of one class or of all: statistics and a slice image",
     [](CLI::App& app) -> geosem::cli::RunFn {
       auto a = std::make_shared<EsdfArgs>();
       app.add_option("--map", a->map, "Map file")->required();
       app.add_option("--class", a->cls, "Distances to this class only, e.g. Hedge (default: any class)");
       app.add_option("--max-distance", a->max_distance, "How far the field reaches (m)")->capture_default_str();
       app.add_option("--min-weight", a->min_weight, "Evidence filter in observations (default: what the run's mesh used)");
       app.add_option("--out", a->out, "PNG of a horizontal slice (class of the nearest surface, darker with distance)");
       app.add_option("--z", a->z, "Height of the slice (m; default: 0.5 m above the lowest surface point)");
       app.add_option("--json", a->json_out, "Statistics as JSON");
       app.add_option("--connectivity", a->connectivity, "Neighbours a surface point spreads to while the field is built: 26, or 6 (1.7x faster, "
                      "distances at voxel centres up to 0.3 voxel long instead of 0.14)")
           ->check(CLI::IsMember({6, 18, 26}))
           ->capture_default_str();
       app.add_flag("--compare-exact", a->compare_exact,
                    "Check the field against a k-d tree over the same surface points and time that");
       app.add_option("--export-occupancy", a->occupancy,
                      "The dense occupancy grid the field starts from, as .npy (z, y, x), for SciPy");
       app.add_option("--export-sample", a->sample, "CSV of 100,000 random voxels with the field's distance");
       return [a] { return RunEsdf(*a); };
     }});

}  // namespace
