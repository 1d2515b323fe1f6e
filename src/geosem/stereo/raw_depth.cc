#include "geosem/stereo/raw_depth.h"

#include <sstream>

#include "geosem/core/error.h"

namespace geosem::stereo {

void RawDepthOptions::Check() const {
  GEOSEM_CHECK(method == "sgbm" || method == "elas" || method == "gt", "raw depth method must be sgbm, elas or gt, got '",
               method, "'");
  GEOSEM_CHECK(num_disparities > 0, "raw depth num_disparities must be > 0, got ", num_disparities);
  SgbmModeFromName(sgbm_mode);  // --sgbm-mode: an unknown name is an error naming the known ones
  GEOSEM_CHECK(min_depth_m >= 0 && max_depth_m > min_depth_m, "raw depth range must satisfy 0 <= min < max, got ",
               min_depth_m, "..", max_depth_m);
}

MatcherConfig RawDepthOptions::Matcher() const {
  MatcherConfig c;
  c.num_disparities = num_disparities;
  c.sgbm.mode = SgbmModeFromName(sgbm_mode);
  c.sgbm.use_color = !gray;
  c.sgbm.pad_left = pad_left;
  c.Check();
  return c;
}

StereoDepthOptions RawDepthOptions::Depth() const {
  StereoDepthOptions d;
  d.min_depth_m = min_depth_m;
  d.max_depth_m = max_depth_m;
  return d;
}

bool StereoSetting(const std::string& stereo_config, const std::string& key, std::string* value) {
  // The value after " key=" (or at the start), up to the next space.
  for (size_t at = stereo_config.find(key + "="); at != std::string::npos; at = stereo_config.find(key + "=", at + 1)) {
    if (at != 0 && stereo_config[at - 1] != ' ') continue;
    const size_t from = at + key.size() + 1;
    *value = stereo_config.substr(from, stereo_config.find(' ', from) - from);
    return true;
  }
  return false;
}

void ReadSgbmVariant(const std::string& stereo_config, RawDepthOptions* options) {
  const auto value = [&](const char* key, std::string* out) { return StereoSetting(stereo_config, key, out); };
  std::string v;
  if (!value("method", &v) || v != "sgbm") return;  // only SGBM's settings have a variant
  if (value("mode", &v)) {
    SgbmModeFromName(v);  // an unknown variant is an error naming the known ones
    options->sgbm_mode = v;
  }
  // A true/false field; left as it is when absent.
  const auto flag = [&](const char* key, bool* out) {
    if (!value(key, &v)) return;
    GEOSEM_CHECK(v == "true" || v == "false", "stereo settings '", stereo_config, "': ", key, " must be true or false, got '", v, "'");
    *out = v == "true";
  };
  bool color = !options->gray;
  flag("use_color", &color);
  options->gray = !color;
  flag("pad_left", &options->pad_left);
}

std::string RawDepthOptions::ToString() const {
  std::ostringstream os;
  if (method == "gt") return "method=gt";
  os << Matcher().ToString(method) << " min_depth=" << min_depth_m << " max_depth=" << max_depth_m;
  return os.str();
}

DepthImage ComputeRawDepth(const StereoFrame& frame, const RawDepthOptions& options, const std::string& where) {
  if (options.method == "gt") {
    GEOSEM_CHECK(!frame.left.depth.empty(), where, ": raw depth 'gt' needs the GT depth (_dmap.bin) of the left image");
    return frame.left.depth;
  }
  // Matchers are cheap to make; one per call keeps this thread safe.
  const auto matcher = CreateMatcher(options.method, options.Matcher());
  return DepthFromStereo(frame, *matcher, options.Depth(), where);
}

}  // namespace geosem::stereo
