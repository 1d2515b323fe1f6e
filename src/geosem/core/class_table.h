// The class table: 3DRMS class ids, names and colours. The single place these live; nothing
// else in geosem hard-codes a class id, name or colour.
//
// Ids (../shared/data/3drms/calibration/labels.yaml): 0 Unknown (ignored), 1 Grass, 2 Ground,
// 3 Pavement, 4 Hedge, 5 Topiary, 6 Rose, 7 Obstacle, 8 Tree, 9 Background (sky and everything
// outside the garden). Colours are colors.yaml's 0-1 floats scaled by 255 and rounded.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "geosem/core/image.h"

namespace geosem {

struct ClassInfo {
  uint8_t id;
  const char* name;
  Rgb8 color;
};

class ClassTable {
 public:
  static constexpr uint8_t kUnknown = 0;
  static constexpr uint8_t kGrass = 1;
  static constexpr uint8_t kGround = 2;
  static constexpr uint8_t kPavement = 3;
  static constexpr uint8_t kHedge = 4;
  static constexpr uint8_t kTopiary = 5;
  static constexpr uint8_t kRose = 6;
  static constexpr uint8_t kObstacle = 7;
  static constexpr uint8_t kTree = 8;
  static constexpr uint8_t kBackground = 9;
  static constexpr int kNumIds = 10;  // ids 0..9

  static const std::vector<ClassInfo>& All();
  static const ClassInfo& Get(uint8_t id);  // throws geosem::Error for id >= kNumIds
  static Rgb8 Color(uint8_t id);            // black for unknown ids
  static const char* Name(uint8_t id);
  // Id for a case-insensitive name; throws geosem::Error naming the list of valid names.
  static uint8_t IdFromName(const std::string& name);
  // Id whose colour is exactly c, or -1 if no class has that colour.
  static int IdFromColor(const Rgb8& c);

  // Ids above kBackground map to kBackground, as the 3DRMS challenge does (real 2017 data has
  // id 11); valid ids are returned unchanged.
  static uint8_t ToChallengeId(uint8_t raw_id) { return raw_id > kBackground ? kBackground : raw_id; }

  // The ids that are fused into 3D maps by default: 1..9 (Unknown is never fused).
  static std::vector<uint8_t> FusedIds();
  // The ids of solid garden surfaces (1..8): what the GT point cloud and the 3DRMS submission use.
  static std::vector<uint8_t> SurfaceIds();
};

// Colourises a label image with the class colours.
ImageRgb ColorizeLabels(const LabelImage& labels);

}  // namespace geosem
