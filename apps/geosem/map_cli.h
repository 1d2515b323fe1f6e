// Helpers shared by the `geosem map` commands (cmd_map.cc, cmd_map_distance.cc).
#pragma once

#include <nlohmann/json.hpp>

#include <algorithm>
#include <sstream>
#include <string>
#include <vector>

#include "geosem/core/class_table.h"
#include "geosem/core/error.h"
#include "geosem/map/tsdf_map.h"

namespace geosem::cli {

inline nlohmann::json ParseMeta(const std::string& text) {
  const nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
  return j.is_object() ? j : nlohmann::json::object();
}

// Class names (comma-separated, case-insensitive) -> ids, each in the map's class table.
inline std::vector<uint8_t> ParseClasses(const std::string& s, const TsdfMap& map, const std::string& path) {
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
inline std::string WorldFilePath(const std::string& png) {
  return png.size() > 4 && png.substr(png.size() - 4) == ".png" ? png.substr(0, png.size() - 4) + ".json"
                                                                : png + ".json";
}

inline double DefaultMinWeight(const nlohmann::json& meta) {
  return meta.contains("mesh_min_weight") && meta["mesh_min_weight"].is_number() ? meta["mesh_min_weight"].get<double>()
                                                                                  : 4.0;
}

// --class NAME (one class of the map) -> its id; 0 when `s` is empty.
inline uint8_t ParseOneClass(const std::string& s, const TsdfMap& map, const std::string& path) {
  if (s.empty()) return 0;
  const std::vector<uint8_t> ids = ParseClasses(s, map, path);
  GEOSEM_CHECK(ids.size() == 1, "--class takes one class name, got '", s, "'");
  return ids[0];
}

}  // namespace geosem::cli
