// Training the multi-task network (LibTorch-free header; `geosem train` is its front end).
//
// Data: 3DRMS-layout sequences (every left camera of every frame; the right camera gives the raw
// stereo depth, cached beside the data, raw_depth.h). Every image is brought to the working
// resolution once and kept in memory; each step draws `batch` random crops from it with
// augmentation (scale, crop, horizontal flip, colour jitter), deterministically from
// (seed, epoch, step, slot), so a resumed run sees exactly the batches the uninterrupted one
// would have.
//
// Loss = alpha * depth_scale * mean |lambda - lambda_gt| (GT depth valid, not Unknown / Background)
//      + (1 - alpha) * cross-entropy (Unknown ignored, optional class weights).
// A single-task model (ModelConfig::arch unet / fusenet / fusenet-d / d3net), or one whose other
// task is frozen, has the one term with weight 1.
// Adam; learning rate cosine from `lr` to `lr_min` over all steps (a function of the step, and
// also stored in the checkpoint and restored into the optimiser on resume).
// Checkpoints (weights, Adam state, learning rate, epoch, step, data fingerprint) every
// `checkpoint_minutes` and at each epoch end, written atomically.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "geosem/core/image.h"
#include "geosem/net/distributed.h"
#include "geosem/net/model_file.h"
#include "geosem/net/predictor.h"
#include "geosem/net/raw_depth.h"

namespace geosem::net {

// One held-out frame for validation: the left view (RGB, GT labels, GT depth) and its raw depth.
struct EvalFrame {
  std::string name;  // "<sequence>/vcam_k_fNNNNN"
  View view;
  DepthImage raw;
};

struct ValidationResult {
  double score = 0;        // higher is better (logged; the last epoch is shipped, not the best)
  std::string json = "{}"; // metrics as a JSON object
  std::string line;        // one-line summary for the log
};
using Validator = std::function<ValidationResult(const DepthSemanticsPredictor&, const std::vector<EvalFrame>&)>;

struct TrainOptions {
  ModelConfig model;                 // architecture, width, working resolution, depth input
  RawDepthOptions raw;               // how the raw depth input is made (method = model.depth_input)
  std::vector<std::string> data;     // training sequences or dataset roots
  std::vector<std::string> val;      // validation sequences or roots (may be empty)
  std::vector<int> cams = {0, 2, 4, 6, 8};  // left cameras used
  int epochs = 30;                   // passes over the training images
  int batch = 8;                     // crops per step
  int crop_width = 160;              // training crop at working scale (the working image is 320x240)
  int crop_height = 120;
  double lr = 1e-3;                  // Adam learning rate at step 0
  double lr_min = 2e-5;              // cosine schedule's end
  double alpha = 0.5;                // weight of the depth loss (1 - alpha: semantics)
  double depth_scale = 10.0;         // depth L1 is on 10 * lambda (0.1 = a 1 % depth error)
  std::string class_weights = "none";// none | sqrt (sqrt of median frequency / frequency, clipped 0.2..5) | w1,...,wC
  double scale_min = 0.8, scale_max = 1.25;  // random rescale of the working image before cropping
  bool flip = true;                  // random horizontal flip
  double jitter = 0.2;               // colour jitter amplitude (brightness, contrast, saturation)
  uint64_t seed = 1;                 // initialisation, data order and augmentation
  std::string out;                   // the model file written at the end (float16)
  std::string checkpoint;            // default: <out>.ckpt
  double checkpoint_minutes = 5;     // time between checkpoints (also one at each epoch end)
  bool resume = false;               // continue from `checkpoint` if it exists
  int threads = 0;                   // LibTorch threads (0 = all cores)
  bool channels_last = false;        // train on channels-last (NHWC) tensors (CPU; docs/net.md,
                                     // "Training speed"): the same model to float rounding, faster
  std::string device = "cpu";        // cpu | cuda
  int64_t max_steps = 0;             // stop (with a checkpoint) after this many steps in total (0 = off; tests)
  int val_every = 1;                 // validate every N epochs (and after the last)
  bool progress = true;              // progress line on stderr
  Validator validate;                // metrics on the validation frames (optional)
  int max_images = 0;                // use at most this many training images, evenly spaced over the
                                     // sorted list (0 = all; the experiments' --budget images=N)
  // Transfer (docs/baselines.md): start from the weights of `init` (a model file or checkpoint of
  // the same arch, width, class count and depth head; ignored when resuming a checkpoint) and keep
  // the named parts (NetImpl::Parts: encoder, semantics, depth) fixed: their parameters get no
  // gradient and their BatchNorm layers stay in eval mode, so neither weights nor running
  // statistics change. A task whose part is frozen has no loss, so a frozen depth path needs no
  // GT depth in the data (a labelled-only dataset).
  std::string init;
  std::vector<std::string> freeze;
  // Weight of the uncertainty head's Laplace NLL in the loss (models with ModelConfig::uncertainty).
  double uncertainty_weight = 0.1;
  // Data-parallel training (distributed.h, docs/net.md): `batch` is each rank's batch, so a step
  // trains on world_size * batch crops. Each epoch's shuffled image list is cut into global batches
  // and rank r computes on the r-th `batch` of each (its shard: disjoint, covering, reshuffled
  // every epoch from the shared seed). Gradients are summed over the ranks in buckets that overlap
  // the backward pass; every per-pixel mean of the loss (depth L1, cross-entropy) is taken over the
  // global batch, and BatchNorm is synchronised (the global batch's statistics), so N ranks of
  // batch b train as one process of batch N*b does. Rank 0 alone writes the checkpoint, the log,
  // the model and its .train.json, and validates; a checkpoint resumes with any world size whose
  // world_size * batch equals the one it was written with.
  DistOptions dist;
  double bucket_mb = 4;  // gradient bucket size
  // BatchNorm across ranks: "sync" (default) normalises with the global batch's statistics (two
  // small all-reduces per layer and step: the same training at any world size, and per-rank
  // batches of 1-2 crops still get sound statistics); "local" uses each rank's own batch (no
  // per-layer round trips: for many machines on a slow network, at the price of equivalence).
  std::string batchnorm = "sync";

  void Check() const;  // throws geosem::Error naming the bad field
};

struct TrainResult {
  int epochs_done = 0;
  int64_t steps = 0;          // global steps done (including those before a resume)
  double lr = 0;              // learning rate of the last step
  double last_loss = 0;       // mean loss of the last epoch (or of the steps run since start)
  double train_seconds = 0;   // wall time of this invocation
  int num_images = 0;
  std::string history_json;   // per-epoch losses and validation metrics
  bool resumed = false;
  double step_seconds = 0;    // median wall time of a training step in this run
  double comm_seconds = 0;    // of which waiting for other ranks (gradients, BatchNorm, loss), median
};

// Runs (or resumes) training; writes `out` and the checkpoint. Throws geosem::Error before any
// training on missing data files (named), bad options or an unusable checkpoint.
TrainResult Train(const TrainOptions& options);

// The learning rate at global step `step` of `total` (cosine).
double LearningRateAt(const TrainOptions& o, int64_t step, int64_t total);

// Loads the left views + raw depth of sequences (for validation or evaluation). Missing label or
// depth files are errors naming the file.
// `with_raw` false: no stereo (EvalFrame::raw stays empty; for models without a depth input).
std::vector<EvalFrame> LoadEvalFrames(const std::vector<std::string>& dirs, const std::vector<int>& cams,
                                      const RawDepthOptions& raw, bool show_progress, bool with_raw = true);

// Sequence folders under each of `dirs` (a folder with vcam_k/ is itself a sequence; otherwise its
// sub-folders that are). Throws naming a folder with no sequence.
std::vector<std::string> ExpandSequences(const std::vector<std::string>& dirs);

}  // namespace geosem::net
