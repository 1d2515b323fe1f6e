// Raw depth for the network's input: stereo (SGBM / ELAS through stereo/) or GT, and its cache.
//
// Training computes the raw stereo depth of every training frame once and caches it beside the
// data, in <sequence>/.geosem-cache/raw-<method>-<key>/vcam_k_fNNNNN_dmap.bin, where <key> is a
// hash of the stereo settings (RawDepthOptions::ToString). The folder's manifest.json, written
// last, lists every frame with the size and modification time of its two source images; a cache
// whose manifest is missing, of other settings, or whose sources changed is recomputed, never
// used. Each file is written atomically, so a killed run leaves no half-written file that counts.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "geosem/core/image.h"
#include "geosem/io/rdms.h"
#include "geosem/stereo/factory.h"
#include "geosem/stereo/depth.h"

namespace geosem::net {

struct RawDepthOptions {
  std::string method = "sgbm";   // sgbm | elas | gt (GT depth as the "raw" input, for ablations)
  int num_disparities = 64;      // disparities searched (0.5 m at the 3 cm, fx 457 rig is 27 px)
  double min_depth_m = 0.3;      // stereo depths below become invalid
  double max_depth_m = 40.0;     // stereo depths above become invalid (sub-pixel disparities)

  void Check() const;            // throws geosem::Error naming the bad field
  std::string ToString() const;  // every setting that changes the result (the cache key)
  stereo::MatcherConfig Matcher() const;
  stereo::StereoDepthOptions Depth() const;
};

// Raw depth of one frame, computed now (no cache). `where` names the frame in errors.
DepthImage ComputeRawDepth(const StereoFrame& frame, const RawDepthOptions& options, const std::string& where);

// Raw depth of the given (left cam, frame) pairs of `seq`, from the cache or computed (in
// parallel) and cached. Returns one image per job, in order.
std::vector<DepthImage> CachedRawDepth(const io::Sequence& seq, const std::vector<std::pair<int, int>>& jobs,
                                       const RawDepthOptions& options, bool show_progress = true);

// The cache folder of `seq` for `options`.
std::string RawDepthCacheDir(const io::Sequence& seq, const RawDepthOptions& options);

}  // namespace geosem::net
