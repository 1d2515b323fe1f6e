#include "geosem/pipeline/stream_record.h"

#include <algorithm>
#include <filesystem>
#include <utility>

#include "geosem/core/fs.h"
#include "geosem/core/timing.h"
#include "geosem/io/rdms.h"

namespace geosem::pipeline {

void StreamRecord::Add(const FrameReport& r, double done_ms) {
  times_.push_back(r.times);
  mesh_blocks_.push_back(r.mesh_blocks);
  mesh_faces_.push_back(r.mesh_faces);
  done_at_.push_back(done_ms);
}

nlohmann::json StreamRecord::TimingsJson(const MapperSummary& sum, double stream_ms, bool overlap) const {
  nlohmann::json t;
  const std::vector<std::pair<const char*, double StageTimes::*>> stages = {
      {"frame_ms", &StageTimes::frame_ms},   {"load_ms", &StageTimes::load_ms},
      {"stereo_ms", &StageTimes::stereo_ms}, {"net_ms", &StageTimes::net_ms},
      {"filter_ms", &StageTimes::filter_ms}, {"integrate_ms", &StageTimes::integrate_ms},
      {"mesh_ms", &StageTimes::mesh_ms}};
  nlohmann::json med;
  for (const auto& [name, f] : stages) {
    std::vector<double> v;
    for (const auto& x : times_) v.push_back(x.*f);
    t[name] = v;
    med[name] = Median(v);
  }
  std::vector<double> interval;
  for (size_t i = 0; i < done_at_.size(); ++i) interval.push_back(done_at_[i] - (i ? done_at_[i - 1] : 0.0));
  t["frame_interval_ms"] = interval;
  t["mesh_blocks"] = mesh_blocks_;
  t["mesh_faces"] = mesh_faces_;
  t["median"] = med;
  t["pairs"] = sum.frames;
  t["stream_ms"] = stream_ms;
  t["per_pair_ms"] = stream_ms / std::max<size_t>(1, sum.frames);
  t["evidence_filter_ms"] = sum.filter_weight_ms;
  t["final_mesh_ms"] = sum.final_mesh_ms;
  t["overlap"] = overlap;
  t["frame_ms_definition"] =
      "wall time of one stereo pair from the start of its first stage (load) to its mesh update; with overlap "
      "it includes waiting for the previous pair's stages; per_pair_ms = stream wall time / pairs";
  return t;
}

void WriteSampleFrame(const std::string& dir, const FrameReport& r) {
  const std::string stem = io::FramePath(dir, r.cam, r.frame, "");
  EnsureDirectory(std::filesystem::path(stem).parent_path().string());
  io::WriteDmap(stem + "_dmap.bin", r.depth);
  io::WriteDmap(stem + "_fused_dmap.bin", r.fused_depth);
  if (!r.raw_depth.empty()) io::WriteDmap(stem + "_raw_dmap.bin", r.raw_depth);
  if (!r.labels.empty()) io::WriteLabelPng(stem + "_sem.png", r.labels);
}

}  // namespace geosem::pipeline
