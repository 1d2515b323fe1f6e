#include "geosem/stereo/factory.h"

#include <sstream>

#include "geosem/core/error.h"

namespace geosem::stereo {

std::vector<std::string> MatcherNames() { return {"sgbm", "elas"}; }

void MatcherConfig::Check() const {
  GEOSEM_CHECK(min_disparity >= 0, "--min-disparity (MatcherConfig.min_disparity) must be >= 0, got ", min_disparity);
  GEOSEM_CHECK(num_disparities > 0 && min_disparity + num_disparities <= 4096,
               "--ndisp (MatcherConfig.num_disparities) must be 1..", 4096 - min_disparity,
               " (the largest disparity searched, --min-disparity + --ndisp - 1, is at most 4095), got ", num_disparities);
  sgbm.Check();
  ElasFor().Check();
}

ElasOptions MatcherConfig::ElasFor() const {
  ElasOptions o = elas;
  o.disp_min = min_disparity;
  o.disp_max = min_disparity + num_disparities - 1;
  return o;
}

void MatcherConfig::CheckFitsWidth(const std::string& method, int width, const std::string& where) const {
  // An image a few pixels wide is not a stereo image (a damaged or wrong file), whatever --ndisp.
  GEOSEM_CHECK(width >= 16, where, ": the image is only ", width,
               " pixel(s) wide: too small for stereo matching (at least 16 pixels; a damaged or wrong image?)");
  const int searched = method == "sgbm" ? SgbmSearchedDisparities(num_disparities) : num_disparities;
  GEOSEM_CHECK(min_disparity + searched < width, where, ": disparity range ", min_disparity, "..",
               min_disparity + num_disparities - 1,
               method == "sgbm" && searched != num_disparities ? " (searched up to " + std::to_string(min_disparity + searched - 1) + ")" : "",
               " does not fit an image ", width, " pixels wide (use a smaller --ndisp)");
}

std::string MatcherConfig::ToString(const std::string& method) const {
  std::ostringstream os;
  os << "method=" << method << " min_disparity=" << min_disparity << " num_disparities=" << num_disparities;
  if (method == "sgbm") os << " " << sgbm.ToString();
  if (method == "elas") {
    std::string e = ElasFor().ToString();
    for (char& c : e)
      if (c == '\n') c = ' ';
    os << " " << e;
  }
  return os.str();
}

std::unique_ptr<StereoMatcher> CreateMatcher(const std::string& name, const MatcherConfig& config) {
  config.Check();
  if (name == "sgbm") return MakeSgbmMatcher(config.sgbm, config.min_disparity, config.num_disparities);
  if (name == "elas") return MakeElasMatcher(config.ElasFor());
  std::string known;
  for (const auto& n : MatcherNames()) known += (known.empty() ? "" : ", ") + n;
  Fail("stereo method '", name, "': expected one of ", known);
}

}  // namespace geosem::stereo
