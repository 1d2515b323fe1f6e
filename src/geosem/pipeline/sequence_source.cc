#include "geosem/pipeline/sequence_source.h"

#include <algorithm>
#include <cstdio>
#include <set>

#include "geosem/core/error.h"
#include "geosem/io/class_scores.h"

namespace geosem::pipeline {

void SequenceSourceOptions::Check() const {
  GEOSEM_CHECK(!cams.empty(), "--pairs / --cams is empty");
  std::set<int> seen;
  for (int c : cams) {
    GEOSEM_CHECK(c >= 0, "--cams: camera index ", c, " is negative");
    GEOSEM_CHECK(seen.insert(c).second, "--pairs / --cams: camera ", c, " given twice");
    if (stereo) GEOSEM_CHECK(c % 2 == 0, "--pairs: camera ", c, " is not the left camera of a pair");
  }
  GEOSEM_CHECK(frame_step >= 1, "--frame-step must be >= 1, got ", frame_step);
  GEOSEM_CHECK(first_frame < 0 || last_frame < 0 || first_frame <= last_frame, "--first-frame ", first_frame,
               " is after --last-frame ", last_frame);
}

SequenceSource::SequenceSource(const io::Sequence& seq, const SequenceSourceOptions& options)
    : seq_(seq), options_(options) {
  options_.Check();
  const std::vector<int> seq_cams = seq.cameras();
  for (int c : options_.cams) {
    GEOSEM_CHECK(std::binary_search(seq_cams.begin(), seq_cams.end(), c), seq.dir(), ": no vcam_", c, " folder");
    if (options_.stereo)
      GEOSEM_CHECK(std::binary_search(seq_cams.begin(), seq_cams.end(), c + 1), seq.dir(), ": no vcam_", c + 1,
                   " folder (the right camera of pair ", c / 2, ")");
  }
  int kept = 0;
  for (int f : seq.frames()) {
    if (options_.first_frame >= 0 && f < options_.first_frame) continue;
    if (options_.last_frame >= 0 && f > options_.last_frame) continue;
    if (kept++ % options_.frame_step != 0) continue;
    for (int c : options_.cams) {
      // Every selected camera has every rig position the sequence has: a camera without the
      // frame is a damaged sequence, an error unless skip_missing says to go on without it.
      std::string missing;
      for (int k : options_.stereo ? std::vector<int>{c, c + 1} : std::vector<int>{c}) {
        const std::vector<int> fr = seq.frames(k);
        if (missing.empty() && !std::binary_search(fr.begin(), fr.end(), f))
          missing = seq.dir() + "/vcam_" + std::to_string(k) + ": rig position " + std::to_string(f) +
                    " is missing (other cameras have it" + (fr.empty() ? "; vcam_" + std::to_string(k) + " has no frames)" : ")");
      }
      if (missing.empty()) {
        jobs_.emplace_back(c, f);
        continue;
      }
      GEOSEM_CHECK(options_.skip_missing, missing, "; pass --skip-bad-frames to go on without it, or --cams / --pairs to leave the camera out");
      std::fprintf(stderr, "geosem: skipped %s\n", missing.c_str());
      ++skipped_;
    }
  }
  GEOSEM_CHECK(!jobs_.empty(), seq.dir(), ": no frames to map for the cameras and frame range given");
}

std::vector<int> SequenceSource::cameras() const {
  std::vector<int> out;
  for (const auto& j : jobs_)
    if (std::find(out.begin(), out.end(), j.first) == out.end()) out.push_back(j.first);
  return out;
}

bool SequenceSource::Next(FrameInput* in) {
  if (next_ >= jobs_.size()) return false;
  const auto [cam, frame] = jobs_[next_++];
  *in = FrameInput();
  in->where = seq_.name() + "/" + io::FrameStem(cam, frame);
  io::ViewParts parts;
  parts.rgb = options_.rgb;
  parts.depth = options_.gt_depth;
  parts.labels = options_.gt_labels;
  if (options_.stereo) {
    io::ViewParts rp;  // the right view: its image, camera and pose only
    rp.depth = rp.labels = false;
    in->pair = seq_.LoadStereo(cam, frame, parts, &rp);
  } else {
    in->pair.left = seq_.LoadView(cam, frame, parts);
  }
  return true;
}

bool SequenceSource::NextPerceived(PerceivedFrame* f) {
  if (next_ >= jobs_.size()) return false;
  const auto [cam, frame] = jobs_[next_];
  FrameInput in;
  Next(&in);
  View& v = in.pair.left;
  *f = PerceivedFrame();
  f->cam = cam;
  f->frame = frame;
  f->where = in.where;
  f->camera = v.camera;
  f->cam_from_world = v.cam_from_world;
  const int w = v.camera.width, h = v.camera.height;
  if (!options_.depth_dir.empty()) {
    f->depth = io::ReadDmap(io::FramePath(options_.depth_dir, cam, frame, io::kDepthSuffix), w, h, io::DepthRole::kPrediction);
    if (options_.depth_sigma)
      f->depth_sigma = io::ReadUncertaintyMap(io::FramePath(options_.depth_dir, cam, frame, io::kDepthSigmaSuffix), w, h,
                                              io::UncertaintyKind::kDepthSigma);
  } else {
    GEOSEM_CHECK(!v.depth.empty(), f->where, ": no GT depth (_dmap.bin) for --depth gt");
    f->depth = v.depth;
  }
  if (!options_.labels_dir.empty()) {
    if (options_.scores) {
      const std::string p = io::FramePath(options_.labels_dir, cam, frame, io::kScoresSuffix);
      int first_id = 1;
      f->scores = io::ReadClassScores(p, &first_id);
      GEOSEM_CHECK(first_id == 1, p, ": class scores start at id ", first_id, ", the map's classes at 1");
      GEOSEM_CHECK(f->scores.width == w && f->scores.height == h, p, ": scores are ", f->scores.width, "x",
                   f->scores.height, ", expected ", w, "x", h);
    } else {
      const std::string p = io::FramePath(options_.labels_dir, cam, frame, io::kPredLabelSuffix);
      f->labels = io::ReadLabelPng(p);
      GEOSEM_CHECK(f->labels.SameSize(w, h), p, ": label image is ", f->labels.width(), "x", f->labels.height(),
                   ", expected ", w, "x", h);
    }
    if (options_.class_confidence)
      f->class_confidence = io::ReadUncertaintyMap(io::FramePath(options_.labels_dir, cam, frame, io::kClassConfidenceSuffix),
                                                   w, h, io::UncertaintyKind::kConfidence);
  } else if (options_.gt_labels) {
    GEOSEM_CHECK(!v.labels.empty(), f->where, ": no GT labels (_gtr.png) for --labels gt");
    f->labels = v.labels;
  }
  f->gt_depth = std::move(v.depth);
  f->gt_labels = std::move(v.labels);
  return true;
}

}  // namespace geosem::pipeline
