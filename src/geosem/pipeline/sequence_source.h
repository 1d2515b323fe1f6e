// Frames of a 3DRMS-layout sequence, in the order a rig delivers them: for every selected frame
// number, the selected cameras in the order given. As Mapper inputs (stereo pairs), or as
// perceived frames whose depth and labels are files of an earlier run or the GT (what geosem
// fuse feeds the SemanticMapper).
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "geosem/io/rdms.h"
#include "geosem/pipeline/mapper.h"

namespace geosem::pipeline {

struct SequenceSourceOptions {
  std::vector<int> cams = {0, 2, 4, 6, 8};  // the views to map (left cameras of the pairs for stereo)
  bool stereo = true;      // load the right camera (cam + 1) too; a frame without it is an error
  bool rgb = true;         // load the left RGB image (stereo and the network need it)
  bool gt_depth = true;    // load the GT depth when the sequence has it
  bool gt_labels = true;   // load the GT labels when the sequence has it
  std::string depth_dir;   // NextPerceived: depth from DIR/vcam_k/vcam_k_fNNNNN_dmap.bin (else GT)
  std::string labels_dir;  // NextPerceived: labels from DIR/vcam_k/vcam_k_fNNNNN_sem.png (or _scores.bin)
  bool scores = false;     // read _scores.bin (probabilities) from labels_dir instead of _sem.png
  bool depth_sigma = false;       // also read _dsigma.bin from depth_dir (PerceivedFrame::depth_sigma)
  bool class_confidence = false;  // also read _sconf.bin from labels_dir (PerceivedFrame::class_confidence)
  int first_frame = -1;    // frame numbers in [first, last] (-1 = open), every frame_step-th
  int last_frame = -1;
  int frame_step = 1;
  bool skip_missing = false;  // a selected camera without one of the sequence's frames: skipped, not an error

  void Check() const;  // throws geosem::Error naming the flag
};

class SequenceSource {
 public:
  // Throws geosem::Error when a camera is not in the sequence, a pair's right camera is missing,
  // a selected camera lacks one of the sequence's frames (unless skip_missing), or no frame is
  // left to map.
  SequenceSource(const io::Sequence& seq, const SequenceSourceOptions& options);

  // (camera, frame) of every input, in order.
  const std::vector<std::pair<int, int>>& jobs() const { return jobs_; }
  size_t size() const { return jobs_.size(); }
  // Inputs left out because a camera lacked the frame (skip_missing).
  size_t skipped() const { return skipped_; }
  // The cameras that deliver inputs, in order.
  std::vector<int> cameras() const;

  // Loads the next input (false at the end). Advances even when loading throws, so a caller
  // that skips bad frames goes on with the next one.
  bool Next(FrameInput* input);
  // The next view as a perceived frame (not yet finished: see FinishFrame): depth from
  // depth_dir, else the GT depth (an error naming the frame when it has none); labels from
  // labels_dir (scores with `scores`), else the GT labels when gt_labels, else none.
  bool NextPerceived(PerceivedFrame* frame);

 private:
  const io::Sequence& seq_;
  SequenceSourceOptions options_;
  std::vector<std::pair<int, int>> jobs_;
  size_t next_ = 0;
  size_t skipped_ = 0;
};

}  // namespace geosem::pipeline
