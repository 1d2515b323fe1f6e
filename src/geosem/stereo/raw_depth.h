// Raw depth: the stereo depth the network takes as input (and the pipeline fuses as "sgbm" /
// "elas"), with the exact settings the shipped models were trained with. "gt" hands the frame's
// GT depth through (ablations). The settings' ToString is the key of training's stereo cache
// (net/raw_depth.h) and is stored in every model file, so inference computes its input exactly
// as training did.
#pragma once

#include <string>

#include "geosem/core/frame.h"
#include "geosem/core/image.h"
#include "geosem/stereo/depth.h"
#include "geosem/stereo/factory.h"

namespace geosem::stereo {

struct RawDepthOptions {
  std::string method = "sgbm";   // sgbm | elas | gt (GT depth as the "raw" input, for ablations)
  int num_disparities = 64;      // disparities searched (0.5 m at the 3 cm, fx 457 rig is 27 px)
  double min_depth_m = 0.3;      // stereo depths below become invalid
  double max_depth_m = 40.0;     // stereo depths above become invalid (sub-pixel disparities)
  // SGBM's variant and input (the shipped model was trained on sgbm, colour; geosem infer
  // --sgbm-mode / --gray measure the others through the network: docs/stereo.md).
  std::string sgbm_mode = "sgbm";  // sgbm | hh | 3way | hh4
  bool gray = false;
  bool pad_left = false;           // SGBM also matches the left border (SgbmOptions::pad_left)

  void Check() const;            // throws geosem::Error naming the bad field
  std::string ToString() const;  // every setting that changes the result (the cache key)
  MatcherConfig Matcher() const;
  StereoDepthOptions Depth() const;
};

// Raw depth of one frame, computed now (no cache); thread safe. `where` names the frame in errors.
// One field of a stereo settings string (ToString's "key=value" words): false when absent.
bool StereoSetting(const std::string& stereo_config, const std::string& key, std::string* value);

// The SGBM variant and input a stereo settings string (ToString's, as stored in a model file)
// records: its "mode=", "use_color=" and "pad_left=" fields. Fields the string lacks keep their values (old
// model files record no mode: they were all sgbm, colour); a string of another method changes
// nothing. An unknown mode is an Error.
void ReadSgbmVariant(const std::string& stereo_config, RawDepthOptions* options);

DepthImage ComputeRawDepth(const StereoFrame& frame, const RawDepthOptions& options, const std::string& where);

}  // namespace geosem::stereo
