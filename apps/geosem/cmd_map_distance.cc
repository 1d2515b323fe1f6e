// geosem map query|esdf: distances in a saved map (a run's map.gstsdf), to any surface or to one class,
// without re-running anything (maptools/esdf.h, maptools/map_tools.h; shared helpers: map_cli.h).
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <memory>
#include <random>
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
#include "geosem/io/npy.h"
#include "geosem/io/png.h"
#include "geosem/map/map_io.h"
#include "geosem/maptools/esdf.h"
#include "geosem/maptools/map_tools.h"
#include "geosem/mesh/mesher.h"

namespace {

using namespace geosem;
using nlohmann::json;
using cli::DefaultMinWeight;
using cli::ParseClasses;
using cli::ParseMeta;
using cli::WorldFilePath;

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
  const uint8_t class_id = cli::ParseOneClass(a.cls, map, a.map);
  const std::vector<Eigen::Vector3d> pts = maptools::ReadQueryPoints(a.points);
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
  const uint8_t class_id = cli::ParseOneClass(a.cls, map, a.map);
  const double w = a.min_weight >= 0 ? a.min_weight : DefaultMinWeight(ParseMeta(meta_text));
  const TriangleMesh mesh = maptools::MeshMap(map, w);
  std::vector<Eigen::Vector3f> sites;
  std::vector<uint8_t> labels;
  maptools::SurfaceSites(mesh, class_id, &sites, &labels);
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
    const maptools::EsdfComparison c = maptools::CompareWithExact(field, sites);
    j["exact"] = {{"kd_build_ms", c.kd_build_ms},
                  {"kd_query_us", c.kd_query_us},
                  {"kd_all_voxels_ms", c.kd_all_voxels_ms},
                  {"voxels_compared", c.voxels_compared},
                  {"fraction_equal", c.fraction_equal},
                  {"fraction_within_tenth_voxel", c.fraction_within_tenth_voxel},
                  {"fraction_within_voxel", c.fraction_within_voxel},
                  {"worst_voxels", c.worst_voxels}};
    std::printf("  against a k-d tree over the same points at %zu voxel centres: %.2f %% equal, %.3f %% within 0.1 voxel, "
                "%.3f %% within a voxel, worst %.3f voxel; the k-d tree: %.0f ms to build, %.2f us per query, %.0f ms "
                "for all %zu voxels (x%.1f the ESDF)\n",
                c.voxels_compared, 100 * c.fraction_equal, 100 * c.fraction_within_tenth_voxel,
                100 * c.fraction_within_voxel, c.worst_voxels, c.kd_build_ms, c.kd_query_us, c.kd_all_voxels_ms,
                field.num_voxels(), c.kd_all_voxels_ms / std::max(1e-3, field.build_ms()));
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
