// What a run over a stream of pairs records per pair, and the run folder's timings.json of it
// (geosem run; io/run_layout.h names the file): per-stage times, the meshing work, the interval
// between finished pairs, and the sample frames written for the report.
#pragma once

#include <nlohmann/json.hpp>

#include <string>
#include <vector>

#include "geosem/pipeline/mapper.h"

namespace geosem::pipeline {

class StreamRecord {
 public:
  // One finished pair; `done_ms` = the stream's clock when its fusion finished.
  void Add(const FrameReport& report, double done_ms);
  size_t size() const { return times_.size(); }

  // timings.json: one list per stage (frame_ms, load_ms, stereo_ms, net_ms, filter_ms,
  // integrate_ms, mesh_ms), frame_interval_ms, mesh_blocks, mesh_faces, their medians, pairs,
  // stream_ms, per_pair_ms, the evidence filter's and the final mesh's time.
  nlohmann::json TimingsJson(const MapperSummary& summary, double stream_ms, bool overlap) const;

 private:
  std::vector<StageTimes> times_;
  std::vector<size_t> mesh_blocks_, mesh_faces_;
  std::vector<double> done_at_;
};

// Writes a pair's depth before the filters (_dmap.bin), fused depth (_fused_dmap.bin), stereo
// depth (_raw_dmap.bin, when stereo ran) and labels (_sem.png) under dir/vcam_k/ (the report's
// sample frames).
void WriteSampleFrame(const std::string& dir, const FrameReport& report);

}  // namespace geosem::pipeline
