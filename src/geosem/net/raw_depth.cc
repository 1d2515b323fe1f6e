#include "geosem/net/raw_depth.h"

#include <tbb/parallel_for.h>

#include <atomic>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "geosem/core/error.h"
#include "geosem/core/fs.h"
#include "geosem/core/progress.h"
#include "geosem/io/png.h"
#include "geosem/io/run_folder.h"

namespace geosem::net {

namespace fs = std::filesystem;

namespace {

uint64_t Fnv1a(const std::string& s) {
  uint64_t h = 1469598103934665603ull;
  for (unsigned char c : s) h = (h ^ c) * 1099511628211ull;
  return h;
}

nlohmann::json SourceStamp(const std::string& path) {
  std::error_code ec;
  const auto size = fs::file_size(path, ec);
  GEOSEM_CHECK(!ec, path, ": cannot stat (", ec.message(), ")");
  const auto t = fs::last_write_time(path, ec);
  GEOSEM_CHECK(!ec, path, ": cannot stat (", ec.message(), ")");
  return {{"size", size}, {"mtime", static_cast<int64_t>(t.time_since_epoch().count())}};
}

std::string Hex32(uint32_t v) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "%08x", v);
  return buf;
}

std::string CacheFile(const std::string& dir, int cam, int frame) {
  return dir + "/" + io::FrameStem(cam, frame) + io::kDepthSuffix;
}

}  // namespace

std::string RawDepthCacheDir(const io::Sequence& seq, const RawDepthOptions& options) {
  char key[17];
  std::snprintf(key, sizeof key, "%016llx", static_cast<unsigned long long>(Fnv1a(options.ToString())));
  return seq.dir() + "/.geosem-cache/raw-" + options.method + "-" + std::string(key, 12);
}

std::vector<DepthImage> CachedRawDepth(const io::Sequence& seq, const std::vector<std::pair<int, int>>& jobs,
                                       const RawDepthOptions& options, bool show_progress) {
  options.Check();
  std::vector<DepthImage> out(jobs.size());
  io::ViewParts parts;
  parts.labels = false;
  parts.depth = options.method == "gt";
  if (options.method == "gt") {
    tbb::parallel_for(size_t(0), jobs.size(), [&](size_t i) {
      out[i] = seq.LoadView(jobs[i].first, jobs[i].second, parts).depth;
      GEOSEM_CHECK(!out[i].empty(), seq.Path(jobs[i].first, jobs[i].second, io::kDepthSuffix),
                   ": missing (raw depth 'gt' needs GT depth)");
    });
    return out;
  }
  const std::string dir = RawDepthCacheDir(seq, options);
  const std::string manifest_path = dir + "/manifest.json";
  // The manifest: settings + one stamp per frame; frames it lists are valid cache entries.
  nlohmann::json manifest;
  if (FileExists(manifest_path)) {
    try {
      manifest = nlohmann::json::parse(ReadFileText(manifest_path));
      if (manifest.value("settings", "") != options.ToString()) manifest = nlohmann::json();
    } catch (const std::exception&) {
      manifest = nlohmann::json();  // unreadable manifest: the cache is not used
    }
  }
  if (!manifest.is_object()) manifest = nlohmann::json::object();
  if (!manifest.contains("frames")) manifest["frames"] = nlohmann::json::object();
  manifest["settings"] = options.ToString();
  std::vector<nlohmann::json> stamps(jobs.size());
  std::vector<char> hit(jobs.size(), 0);
  std::vector<std::string> expected_crc(jobs.size()), written_crc(jobs.size());
  for (size_t i = 0; i < jobs.size(); ++i) {
    const auto [cam, frame] = jobs[i];
    stamps[i] = {{"left", SourceStamp(seq.Path(cam, frame, io::kImageSuffix))},
                 {"right", SourceStamp(seq.Path(cam + 1, frame, io::kImageSuffix))}};
    const std::string name = io::FrameStem(cam, frame);
    const nlohmann::json& frames = manifest["frames"];
    hit[i] = frames.contains(name) && frames[name].is_object() && frames[name].value("left", nlohmann::json()) == stamps[i]["left"] &&
             frames[name].value("right", nlohmann::json()) == stamps[i]["right"] && frames[name].contains("crc32") &&
             FileExists(CacheFile(dir, cam, frame));
    if (hit[i]) expected_crc[i] = frames[name]["crc32"].get<std::string>();
  }
  size_t misses = 0;
  std::atomic<size_t> recomputed{0};
  for (char h : hit) misses += !h;
  if (misses > 0) EnsureDirectory(dir);
  Progress progress("raw depth " + options.method + " " + seq.name(), misses, "frames", show_progress && misses > 0);
  tbb::parallel_for(size_t(0), jobs.size(), [&](size_t i) {
    const auto [cam, frame] = jobs[i];
    if (hit[i]) {
      // The entry is used only when its bytes are the ones written (CRC-32 in the manifest): a
      // damaged or replaced cache file is recomputed, never trained on.
      const std::string file = CacheFile(dir, cam, frame);
      try {
        if (Hex32(io::FileCrc32(file)) == expected_crc[i]) {
          // The cache file has the left image's size (read from the PNG header only).
          int w = 0, h = 0;
          io::ReadPngSize(seq.Path(cam, frame, io::kImageSuffix), &w, &h);
          out[i] = io::ReadDmap(file, w, h, io::DepthRole::kPrediction);
          written_crc[i] = expected_crc[i];
          return;
        }
        std::fprintf(stderr, "geosem: %s: changed since it was cached (CRC-32 mismatch); recomputing it\n", file.c_str());
      } catch (const Error&) {
        // unreadable entry: recompute
      }
      hit[i] = 0;
      ++recomputed;
    }
    const StereoFrame f = seq.LoadStereo(cam, frame, parts);
    out[i] = ComputeRawDepth(f, options, seq.Path(cam, frame, io::kImageSuffix));
    io::WriteDmap(CacheFile(dir, cam, frame), out[i]);
    written_crc[i] = Hex32(io::FileCrc32(CacheFile(dir, cam, frame)));
    progress.Advance();
  });
  progress.Finish();
  if (misses > 0 || recomputed > 0) {
    for (size_t i = 0; i < jobs.size(); ++i) {
      nlohmann::json entry = stamps[i];
      entry["crc32"] = written_crc[i];
      manifest["frames"][io::FrameStem(jobs[i].first, jobs[i].second)] = entry;
    }
    WriteFileAtomic(manifest_path, [&](std::ostream& os) { os << manifest.dump(1) << "\n"; });
  }
  return out;
}

}  // namespace geosem::net
