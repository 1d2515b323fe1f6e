// Raw depth for the network's input: stereo (SGBM / ELAS through stereo/) or GT, and its cache.
//
// Training computes the raw stereo depth of every training frame once and caches it beside the
// data, in <sequence>/.geosem-cache/raw-<method>-<key>/vcam_k_fNNNNN_dmap.bin, where <key> is a
// hash of the stereo settings (RawDepthOptions::ToString). The folder's manifest.json, written
// last, lists every frame with the size and modification time of its two source images and the
// CRC-32 of the cached file; a cache whose manifest is missing, of other settings, whose sources
// changed, or whose file's bytes are not the ones written (damaged, replaced) is recomputed, never
// used. Each file is written atomically, so a killed run leaves no half-written file that counts;
// writes never follow a link planted in the cache (core/output_guard.h).
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "geosem/core/image.h"
#include "geosem/io/rdms.h"
#include "geosem/stereo/factory.h"
#include "geosem/stereo/depth.h"
#include "geosem/stereo/raw_depth.h"

namespace geosem::net {

// The stereo settings and the per-frame computation live in stereo/raw_depth.h (torch-free, used
// by the pipeline too).
using stereo::ComputeRawDepth;
using stereo::RawDepthOptions;

// Raw depth of the given (left cam, frame) pairs of `seq`, from the cache or computed (in
// parallel) and cached. Returns one image per job, in order.
std::vector<DepthImage> CachedRawDepth(const io::Sequence& seq, const std::vector<std::pair<int, int>>& jobs,
                                       const RawDepthOptions& options, bool show_progress = true);

// The cache folder of `seq` for `options`.
std::string RawDepthCacheDir(const io::Sequence& seq, const RawDepthOptions& options);

}  // namespace geosem::net
