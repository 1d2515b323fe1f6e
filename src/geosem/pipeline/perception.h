// Perception: one stereo pair in, one perceived frame out: the depth to fuse (network, stereo or
// GT), the labels or class probabilities to fuse, after the filters. It owns stereo, the network
// (on a dedicated thread) and the filters; it knows nothing of the map. The semantic map
// (semantic_mapper.h) takes what it perceives; Mapper (mapper.h) runs the two overlapped.
//
//   pipeline::PerceptionOptions o;                      // network depth and labels, gradient filter
//   pipeline::Perception perception(o, map_class_ids);  // loads the network
//   pipeline::PerceivedFrame f = perception.Perceive(pair, "garden/vcam_0_f00001");
//
// Per frame:
//   1. stereo   raw depth of the pair (SGBM / ELAS, stereo/raw_depth.h), when the depth source
//               is a stereo method or the network needs it as input (and the filters' second
//               stereo with check_stereo);
//   2. network  refined depth + class probabilities (net::DepthSemanticsPredictor), when the
//               depth or the labels come from it;
//   3. finish   the depth and labels of the chosen sources, checked against the camera, labels
//               mapped to the challenge's ids, then the filters (filter/depth_filter.h).
// Steps 1 and 2 are also callable one at a time (Mapper overlaps them across frames); each is a
// pure function of its frame.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "geosem/core/frame.h"
#include "geosem/core/geometry.h"
#include "geosem/core/image.h"
#include "geosem/core/options.h"
#include "geosem/filter/depth_filter.h"
#include "geosem/stereo/raw_depth.h"

namespace geosem::pipeline {

// Where the depth and the labels that are fused come from (geosem run --depth / --labels).
enum class DepthSource { kNet, kSgbm, kElas, kGt };
enum class LabelSource { kNet, kGt, kNone };
// "net", "sgbm", ... -> the source; geosem::Error naming --depth / --labels otherwise.
DepthSource ParseDepthSource(const std::string& name);
LabelSource ParseLabelSource(const std::string& name);
const char* DepthSourceName(DepthSource s);
const char* LabelSourceName(LabelSource s);

struct PerceptionOptions {
  DepthSource depth = DepthSource::kNet;
  LabelSource labels = LabelSource::kNet;
  // Network labels: fuse the class probabilities (true) or the argmax labels as one-hot (false).
  bool fuse_scores = true;
  std::string model;           // model file; "" = the shipped model (net::DefaultModelPath())
  int net_threads = 0;         // LibTorch threads (0 = all cores)
  bool flip_average = false;   // network test-time mirror averaging (2x the network time)
  bool no_fold_batchnorm = false;  // keep BatchNorm as separate layers (default: folded into the
                                   // convolutions at load, 4-6 % faster; docs/net.md)
  bool no_channels_last = false;   // run the network on NCHW tensors (default: channels-last,
                                   // net::PredictorOptions::channels_last, docs/net.md, "Speed")
  bool channels_last = true;       // --channels-last, the default; kept for old command lines
  bool int8 = false;               // run the model's int8 version (net::PredictorOptions::int8)
  int net_work_width = 0;      // network working resolution (0 = the model's; net::PredictorOptions)
  int net_work_height = 0;
  bool full_res_raw = false;   // network depth: the upsampled correction added to the full-
                               // resolution raw depth (net::PredictorOptions::full_res_raw)
  // The network also returns how sure it is: the expected |depth error| per pixel (needs a model
  // with the uncertainty head) and the class confidence (net::Prediction::depth_sigma,
  // class_confidence). PerceivedFrame carries them when its depth / labels are the network's.
  bool uncertainty = false;
  bool class_confidence = false;  // the class confidence alone (any model)
  // Stereo for depth = sgbm | elas (method is set from `depth`) and for the network's input (the
  // model's own settings, stored in the model file, win; a mismatch is an error).
  stereo::RawDepthOptions stereo;
  // Default: the paper's gradient filter (Background removal + relative gradient 0.05).
  filter::DepthFilterOptions filter = filter::DepthFilterOptions::Preset("gradient");
  // The raw stereo the filters' stereo-support and stereo-agreement steps judge the network's
  // depth by: "" = the network's own input; sgbm | elas: that method, run in addition when it
  // is not the network's input (an independent second estimate for the agreement test).
  std::string check_stereo;
  std::string device = "cpu";  // the network's device: cpu | cuda
  // geosem infer's network rather than the pipeline's: any model architecture, no check of its
  // classes against a map, and its raw depth input `network_input` (sgbm | elas | gt | none;
  // "" = what the model was trained on) with `network_disparities`, where the pipeline takes
  // the model's own stereo settings and refuses others. Only the stereo and network steps are
  // for it (Finish assumes a multitask model).
  bool network_only = false;
  std::string network_input;
  int network_disparities = 64;
  // The network's raw SGBM depth: its variant and input (--sgbm-mode, --gray, --color). Empty /
  // false: what the model file records it was trained on (ReadSgbmVariant). Another than the
  // model's is a warning naming both (docs/stereo.md has what each does to accuracy and time).
  std::string network_sgbm_mode;
  bool network_gray = false;   // --gray: match gray images
  bool network_color = false;  // --color: match colour images (a model trained on gray)
  bool network_pad_left = false;  // --sgbm-pad-left: SGBM also matches the left border

  void Check() const;  // throws geosem::Error naming the flag
  std::string ToString() const;
  bool NeedsNetwork() const { return depth == DepthSource::kNet || labels == LabelSource::kNet; }
  bool NeedsStereo() const { return depth == DepthSource::kSgbm || depth == DepthSource::kElas || NeedsNetwork(); }
};

// The network's settings users choose, declared once (core/options.h) for geosem run, geosem
// infer and the Python Pipeline: --model, --device, --flip-average, --full-res-raw, bound to
// the fields of `o`. (The LibTorch thread count is run's --net-threads and infer's --threads.)
OptionList NetworkOptions(PerceptionOptions* o);

// What perception made of one frame: the view's camera and pose with the depth and labels to fuse.
struct PerceivedFrame {
  int cam = -1, frame = -1;
  std::string where;         // names the frame in errors, e.g. "clear_0288/vcam_0_f00001"
  PinholeCamera camera;
  Rigid3d cam_from_world;
  DepthImage raw_depth;      // stereo depth: the network's input when it runs, else the stereo
                             // depth fused (empty if no stereo ran)
  DepthImage depth;          // the depth given to the filters (network / stereo / GT)
  DepthImage fused_depth;    // after the filters: what is fused
  LabelImage labels;         // the labels (argmax of the probabilities); empty for none
  ClassScores scores;        // the class probabilities to fuse (empty: fuse `labels` as one-hot)
  // With PerceptionOptions::uncertainty (or read from files): the expected |error| (m) of `depth`
  // per pixel and the confidence of `labels` (largest class probability), each empty when its
  // source is not the network. The semantic map weights observations by them (semantic_mapper.h).
  DepthImage depth_sigma;
  ImageF class_confidence;
  filter::FilterStats filter;
  double stereo_ms = 0, net_ms = 0, filter_ms = 0;
  LabelImage gt_labels;      // from the input, when present (for evaluation)
  DepthImage gt_depth;
};

// The last step on its own, for frames whose depth and labels were perceived elsewhere (files
// of an earlier run, a cache of network outputs): `f` has camera, depth and labels and/or
// scores; checks their sizes against the camera (errors name f->where), takes the argmax of the
// scores when there are no labels, maps label ids to the challenge's (above 9: Background), and
// fills fused_depth through `filter` (its stereo steps judge by `stereo`, may be null when the
// filter has none). `class_ids`: the channels scores must have.
void FinishFrame(PerceivedFrame* f, const filter::DepthFilterOptions& filter, const DepthImage* stereo,
                 const std::vector<uint8_t>& class_ids);

class Perception {
 public:
  // Loads the network when a source needs it (geosem::Error on a missing or invalid model, or
  // a model whose classes differ from `class_ids`, the map's channels).
  Perception(const PerceptionOptions& options, const std::vector<uint8_t>& class_ids);
  ~Perception();
  Perception(const Perception&) = delete;
  Perception& operator=(const Perception&) = delete;

  const PerceptionOptions& options() const { return options_; }
  // The network's model file, configuration line ("" when no network is loaded) and size.
  std::string model_path() const;
  std::string model_description() const;
  int64_t num_network_parameters() const;
  // The stereo the network is fed (network_only: none when the model takes no depth), and the
  // stereo settings the model was trained on ("" when it does not say).
  const stereo::RawDepthOptions& network_input() const;
  bool network_input_none() const;
  std::string model_stereo_config() const;

  // Every step on one frame.
  PerceivedFrame Perceive(StereoFrame pair, const std::string& where);

  // The steps one at a time on a frame in flight.
  struct Job {
    StereoFrame pair;
    PerceivedFrame out;
    DepthImage fuse_raw;   // the stereo depth to fuse when it differs from the network's input
    DepthImage check_raw;  // the stereo the filters judge the network's depth by (check_stereo)
    DepthImage net_depth;
    LabelImage net_labels;
    ClassScores net_scores;
    DepthImage net_sigma;
    ImageF net_confidence;
  };
  // Fills job->out's frame identity and camera from job->pair; call first.
  static void Start(Job* job, const std::string& where);
  void RunStereo(Job* job) const;
  void RunNetwork(Job* job);  // on the network's own thread; one frame at a time
  void Finish(Job* job) const;

 private:
  struct Impl;
  PerceptionOptions options_;
  std::vector<uint8_t> class_ids_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace geosem::pipeline
