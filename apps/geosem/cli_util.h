// Small helpers shared by the cmd_*.cc files.
#pragma once

#include <sstream>
#include <string>
#include <vector>

#include "geosem/core/error.h"

namespace geosem::cli {

// Parses "0,2,4" into camera indices. An empty string gives an empty list; an item that is not a
// non-negative integer throws geosem::Error "<command>: --cams expects ...", or "--cams expects
// ..." when `command` is empty (main.cc already prefixes "geosem <command>: error: ").
inline std::vector<int> ParseCamList(const std::string& s, const std::string& command) {
  std::vector<int> out;
  if (s.empty()) return out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) {
    size_t pos = 0;
    int v = -1;
    try {
      v = std::stoi(item, &pos);
    } catch (const std::exception&) {
      pos = 0;
    }
    GEOSEM_CHECK(pos == item.size() && !item.empty() && v >= 0, command, command.empty() ? "" : ": ",
                 "--cams expects comma-separated camera indices, got '", s, "'");
    out.push_back(v);
  }
  return out;
}

}  // namespace geosem::cli
