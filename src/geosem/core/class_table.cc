#include "geosem/core/class_table.h"

#include <algorithm>
#include <cctype>

#include "geosem/core/error.h"

namespace geosem {
namespace {
constexpr uint8_t C(double v) { return static_cast<uint8_t>(v * 255.0 + 0.5); }
constexpr Rgb8 Col(double r, double g, double b) { return Rgb8{C(r), C(g), C(b)}; }
}  // namespace

const std::vector<ClassInfo>& ClassTable::All() {
  static const std::vector<ClassInfo> table = {
      {kUnknown, "Unknown", Col(0, 0, 0)},          {kGrass, "Grass", Col(0, 0.8, 0)},
      {kGround, "Ground", Col(0.3, 0.5, 0)},        {kPavement, "Pavement", Col(0.7, 0.8, 0.9)},
      {kHedge, "Hedge", Col(0.5, 0.5, 0)},          {kTopiary, "Topiary", Col(0, 0.7, 0.7)},
      {kRose, "Rose", Col(0.9, 0, 0)},              {kObstacle, "Obstacle", Col(0.2, 0.2, 0.9)},
      {kTree, "Tree", Col(0.3, 0.7, 0.1)},          {kBackground, "Background", Col(0.1, 0.1, 0.1)},
  };
  return table;
}

const ClassInfo& ClassTable::Get(uint8_t id) {
  GEOSEM_CHECK(id < kNumIds, "class id ", int(id), " is not a 3DRMS class (0..", kNumIds - 1, ")");
  return All()[id];
}

Rgb8 ClassTable::Color(uint8_t id) { return id < kNumIds ? All()[id].color : Rgb8{0, 0, 0}; }

const char* ClassTable::Name(uint8_t id) { return id < kNumIds ? All()[id].name : "Invalid"; }

int ClassTable::IdFromColor(const Rgb8& c) {
  for (const ClassInfo& info : All())
    if (info.color.r == c.r && info.color.g == c.g && info.color.b == c.b) return info.id;
  return -1;
}

uint8_t ClassTable::IdFromName(const std::string& name) {
  auto lower = [](std::string s) {
    std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
    return s;
  };
  std::string valid;
  for (const auto& c : All()) {
    if (lower(c.name) == lower(name)) return c.id;
    valid += std::string(valid.empty() ? "" : ", ") + c.name;
  }
  Fail("unknown class name '", name, "' (expected one of ", valid, ")");
}

std::vector<uint8_t> ClassTable::FusedIds() { return {1, 2, 3, 4, 5, 6, 7, 8, 9}; }
std::vector<uint8_t> ClassTable::SurfaceIds() { return {1, 2, 3, 4, 5, 6, 7, 8}; }

ImageRgb ColorizeLabels(const LabelImage& labels) {
  ImageRgb out(labels.width(), labels.height());
  for (size_t i = 0; i < labels.size(); ++i) out.data()[i] = ClassTable::Color(labels.data()[i]);
  return out;
}

}  // namespace geosem
