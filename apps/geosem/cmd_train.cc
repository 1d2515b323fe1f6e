// geosem train --model multitask|unet|fusenet|fusenet-d|d3net --depth-input sgbm|elas|gt
//              --data DIR... [--val DIR...] --epochs N --out model.pt [--resume]
//              [--init model.pt --freeze encoder,depth]
//              [--world-size N --rank R --dist-init tcp://HOST:PORT|file:///path]: trains the
//              multi-task network or a baseline (docs/net.md, docs/baselines.md), on one process or
//              data-parallel on several (torchrun / Slurm environment variables work too).
#ifdef GEOSEM_HAVE_TORCH
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <sstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "cli_util.h"
#include "command.h"
#include "geosem/eval/net_eval.h"
#include "geosem/io/run_folder.h"
#include "geosem/core/output_guard.h"
#include "geosem/core/error.h"
#include "geosem/core/progress.h"
#include "geosem/core/parallel.h"
#include "geosem/net/distributed.h"
#include "geosem/net/model_file.h"
#include "geosem/net/train.h"
#include "geosem/stereo/raw_depth.h"

namespace {

using namespace geosem;

struct TrainArgs {
  net::TrainOptions o;
  std::string arch = "multitask";
  std::string depth_input = "sgbm";
  std::string cams = "0,2,4,6,8";
  std::string work_size = "320x240";
  std::string crop = "160x120";
  bool no_residual = false;
  bool no_hole_prior = false;
  bool no_flip = false;
  bool quiet = false;
  std::string freeze;
  // Which model settings the command line gave (with --init the others come from the init model).
  bool given_work_size = false, given_crop = false, given_depth_scale = false, given_depth_input = false,
       given_ndisp = false, given_width = false, given_residual = false, given_hole_prior = false,
       given_sgbm_mode = false, given_gray = false, given_pad_left = false;
  bool given_world = false, given_rank = false, given_init = false, given_threads = false;
};

// With --init, every model setting the user did not give comes from the init model (its config and
// the training settings recorded in it): fine-tuning keeps what it promises (a frozen depth branch
// gives the init model's depth). A given setting that differs is printed.
void InheritFromInit(TrainArgs& a) {
  net::TrainOptions& o = a.o;
  const net::ModelFileInfo init = net::ReadModelFileInfo(o.init);
  const net::ModelConfig& c = init.config;
  nlohmann::json settings = nlohmann::json::object();
  {
    const nlohmann::json info = nlohmann::json::parse(init.info_json, nullptr, false);
    if (info.is_object() && info.contains("settings") && info["settings"].is_object()) settings = info["settings"];
  }
  std::vector<std::string> inherited, differ;
  auto size_str = [](int w, int h) { return std::to_string(w) + "x" + std::to_string(h); };
  auto note = [&](bool given, const std::string& flag, const std::string& mine, const std::string& theirs,
                  const std::function<void()>& take) {
    if (mine == theirs) return;
    if (given) {
      differ.push_back(flag + " " + mine + " (the --init model has " + theirs + ")");
    } else {
      take();
      inherited.push_back(flag + " " + theirs);
    }
  };
  note(a.given_work_size, "--work-size", a.work_size, size_str(c.work_width, c.work_height),
       [&] { a.work_size = size_str(c.work_width, c.work_height); });
  if (settings.contains("crop") && settings["crop"].is_array() && settings["crop"].size() == 2) {
    const std::string crop = size_str(settings["crop"][0].get<int>(), settings["crop"][1].get<int>());
    note(a.given_crop, "--crop", a.crop, crop, [&] { a.crop = crop; });
  }
  if (settings.contains("depth_scale") && settings["depth_scale"].is_number()) {
    const double ds = settings["depth_scale"].get<double>();
    std::ostringstream mine, theirs;
    mine << o.depth_scale;
    theirs << ds;
    note(a.given_depth_scale, "--depth-scale", mine.str(), theirs.str(), [&] { o.depth_scale = ds; });
  }
  if (c.UsesDepthInput())
    note(a.given_depth_input, "--depth-input", a.depth_input, c.depth_input, [&] { a.depth_input = c.depth_input; });
  {
    // The raw-depth settings: the disparities searched, from the init model's stereo settings.
    std::string v;
    if (stereo::StereoSetting(c.stereo_config, "num_disparities", &v)) {
      const int nd = std::atoi(v.c_str());
      if (nd > 0)
        note(a.given_ndisp, "--ndisp", std::to_string(o.raw.num_disparities), std::to_string(nd),
             [&] { o.raw.num_disparities = nd; });
    }
  }
  if (a.depth_input == "sgbm" && c.depth_input == "sgbm") {
    // SGBM's variant and input (--sgbm-mode, --gray): the init model's unless given.
    stereo::RawDepthOptions theirs = o.raw;
    theirs.sgbm_mode = "sgbm";  // files without a mode were trained on sgbm, colour
    theirs.gray = false;
    theirs.pad_left = false;  // files without it were trained on SGBM's empty left border
    stereo::ReadSgbmVariant(c.stereo_config, &theirs);
    note(a.given_sgbm_mode, "--sgbm-mode", o.raw.sgbm_mode, theirs.sgbm_mode, [&] { o.raw.sgbm_mode = theirs.sgbm_mode; });
    note(a.given_gray, "--gray", o.raw.gray ? "on" : "off", theirs.gray ? "on" : "off", [&] { o.raw.gray = theirs.gray; });
    note(a.given_pad_left, "--sgbm-pad-left", o.raw.pad_left ? "on" : "off", theirs.pad_left ? "on" : "off",
         [&] { o.raw.pad_left = theirs.pad_left; });
  }
  {
    std::ostringstream mine, theirs;
    mine << o.model.width;
    theirs << c.width;
    note(a.given_width, "--width", mine.str(), theirs.str(), [&] { o.model.width = c.width; });
  }
  note(a.given_residual, "--no-residual", a.no_residual ? "on" : "off", c.residual ? "off" : "on",
       [&] { a.no_residual = !c.residual; });
  note(a.given_hole_prior, "--no-hole-prior", a.no_hole_prior ? "on" : "off", c.hole_prior ? "off" : "on",
       [&] { a.no_hole_prior = !c.hole_prior; });
  if (c.uncertainty && !o.model.uncertainty) {  // a head trained before keeps training (or stays frozen)
    o.model.uncertainty = true;
    inherited.push_back("the uncertainty head");
  }
  std::string line;
  for (const auto& s : inherited) line += (line.empty() ? "" : ", ") + s;
  if (!line.empty()) std::printf("train: from the --init model %s: %s\n", o.init.c_str(), line.c_str());
  for (const auto& d : differ) std::printf("train: note: %s; the given value is used\n", d.c_str());
}

int RunTrain(TrainArgs& a) {
  GEOSEM_CHECK(net::ModelConfig::KnownArch(a.arch), "--model '", a.arch,
               "': must be multitask, unet, fusenet, fusenet-d or d3net");
  net::TrainOptions& o = a.o;
  o.dist = net::ResolveDistOptions(o.dist, a.given_world, a.given_rank, a.given_init);
  o.dist.Check();
  if (o.dist.backend == "auto") o.dist.backend = o.device == "cuda" && net::HaveNccl() ? "nccl" : "gloo";
  // Several ranks on one machine (torchrun sets LOCAL_WORLD_SIZE): share its cores unless --threads.
  if (o.dist.active() && !a.given_threads)
    if (const char* l = std::getenv("LOCAL_WORLD_SIZE"); l && std::atoi(l) > 1)
      o.threads = std::max(1, ResolveThreads(0) / std::atoi(l));
  const bool lead = o.dist.rank == 0;
  if (!lead) a.quiet = true;  // rank 0 alone writes the log
  if (!o.init.empty()) InheritFromInit(a);
  o.model.arch = a.arch;
  o.model.depth_input = a.depth_input;
  o.model.residual = !a.no_residual;
  o.model.hole_prior = !a.no_hole_prior;
  if (!o.model.UsesDepthInput()) {  // unet, d3net: RGB only
    o.model.depth_input = "none";
    o.model.hole_prior = false;
  }
  if (a.arch == "d3net") o.model.residual = false;  // monocular: depth predicted outright
  o.freeze.clear();
  if (!a.freeze.empty()) {
    std::string tok;
    for (size_t i = 0; i <= a.freeze.size(); ++i) {
      if (i == a.freeze.size() || a.freeze[i] == ',') {
        GEOSEM_CHECK(!tok.empty(), "--freeze '", a.freeze, "': empty part name (give e.g. encoder,depth)");
        o.freeze.push_back(tok);
        tok.clear();
      } else {
        tok += a.freeze[i];
      }
    }
  }
  cli::ParseSize(a.work_size, "--work-size", &o.model.work_width, &o.model.work_height);
  cli::ParseSize(a.crop, "--crop", &o.crop_width, &o.crop_height);
  o.raw.method = o.model.depth_input == "none" ? "sgbm" : o.model.depth_input;
  o.model.stereo_config = o.model.depth_input == "none" ? "" : o.raw.ToString();
  o.cams = cli::ParseCamList(a.cams, "");
  o.flip = !a.no_flip;
  o.progress = !a.quiet;
  o.validate = [](const net::DepthSemanticsPredictor& p, const std::vector<net::EvalFrame>& frames) {
    eval::NetEval ev;
    for (const auto& f : frames) {
      const net::Prediction r = p.Predict(f.view.rgb, f.raw);
      ev.Add(f.view.labels, f.view.depth, r.labels, r.depth, f.raw.empty() ? nullptr : &f.raw, f.name);
    }
    net::ValidationResult v;
    const nlohmann::json j = ev.Json(!frames.empty() && !frames[0].raw.empty());
    v.json = j.dump();
    // Semantics: mIoU; depth-only models: minus the relative depth error.
    v.score = j.contains("semantics") ? j["semantics"]["miou_1_8"].get<double>() : -j["depth_refined"]["abs_rel"].get<double>();
    v.line = ev.Line(!frames.empty() && !frames[0].raw.empty());
    return v;
  };
  o.Check();
  {
    // The model file, its checkpoint and its .train.json must not land on an input.
    OutputGuard guard;
    for (const auto& d : o.data) guard.InputFolder(d, "--data");
    for (const auto& d : o.val) guard.InputFolder(d, "--val");
    if (!o.init.empty()) guard.InputFile(o.init, "--init");
    guard.OutputFile(o.out, "--out");
    guard.OutputFile(o.out + ".train.json", "--out's .train.json");
    guard.OutputFile(o.checkpoint.empty() ? o.out + ".ckpt" : o.checkpoint, "the checkpoint (--checkpoint)");
    guard.Check();
    // Sequences geosem rendered must still be the files it wrote (sizes: cheap for GBs of data).
    for (const auto& d : net::ExpandSequences(o.data)) io::VerifyIfGeosemFolder(d, "--data", /*checksums=*/false);
    for (const auto& d : net::ExpandSequences(o.val)) io::VerifyIfGeosemFolder(d, "--val", /*checksums=*/false);
  }
  const net::TrainResult r = net::Train(o);
  if (!lead) {
    std::printf("train: rank %d of %d done: %lld steps, %.0f s, median step %.3f s (%.3f s waiting for the other ranks)\n",
                o.dist.rank, o.dist.world_size, (long long)r.steps, r.train_seconds, r.step_seconds, r.comm_seconds);
    return 0;
  }
  if (o.max_steps > 0 && r.steps >= o.max_steps && r.epochs_done < o.epochs) {
    std::printf("train: stopped at --max-steps %lld (epoch %d of %d), %d images, median step %.3f s; checkpoint %s; resume with --resume\n",
                (long long)r.steps, r.epochs_done + 1, o.epochs, r.num_images, r.step_seconds,
                (o.checkpoint.empty() ? o.out + ".ckpt" : o.checkpoint).c_str());
    return 0;
  }
  std::printf("train: %d epochs, %lld steps, %d images, %.0f s in this run%s, last loss %.4f -> %s (+ %s.train.json)\n",
              r.epochs_done, (long long)r.steps, r.num_images, r.train_seconds, r.resumed ? " (resumed)" : "", r.last_loss,
              o.out.c_str(), o.out.c_str());
  if (o.dist.active())
    std::printf("train: %d ranks x batch %d; median step %.3f s, of which %.3f s waiting for the other ranks (rank 0)\n",
                o.dist.world_size, o.batch, r.step_seconds, r.comm_seconds);
  else
    std::printf("train: median step %.3f s (batch %d)\n", r.step_seconds, o.batch);
  return 0;
}

geosem::cli::Registrar reg({"train", "Train the multi-task network (RGB + raw stereo depth -> refined depth + semantics) or a baseline",
                            [](CLI::App& app) -> geosem::cli::RunFn {
                              auto a = std::make_shared<TrainArgs>();
                              net::TrainOptions& o = a->o;
                              app.add_option("--model", a->arch, "Architecture: multitask, unet (RGB -> S), fusenet (RGB+D -> S), fusenet-d (RGB+D -> D), d3net (RGB -> D)")->default_val("multitask");
                              app.add_option("--init", o.init, "Start from this model's weights (same arch, width, classes; transfer)");
                              app.add_option("--freeze", a->freeze, "Parts kept fixed, comma-separated: encoder, semantics, depth, uncertainty (weights and BatchNorm statistics)");
                              app.add_option("--max-images", o.max_images, "Use at most N training images, evenly spaced (0 = all)")->default_val(0);
                              CLI::Option* f_depth_input = app.add_option("--depth-input", a->depth_input, "Raw depth input: sgbm, elas or gt")->default_val("sgbm");
                              app.add_option("--data", o.data, "Training sequences or dataset roots (several allowed)")->required();
                              app.add_option("--val", o.val, "Validation sequences or roots (metrics every epoch)");
                              app.add_option("--epochs", o.epochs, "Passes over the training images")->default_val(o.epochs);
                              app.add_option("--out", o.out, "Model file written at the end (float16 weights)")->required();
                              CLI::Option* f_width = app.add_option("--width", o.model.width, "Channel multiplier on 64-128-256-512-512")->default_val(o.model.width);
                              CLI::Option* f_work_size = app.add_option("--work-size", a->work_size, "Working resolution WxH (images are resized to it)")->default_val(a->work_size);
                              CLI::Option* f_crop = app.add_option("--crop", a->crop, "Training crop WxH at working scale")->default_val(a->crop);
                              app.add_option("--batch", o.batch, "Crops per step")->default_val(o.batch);
                              app.add_option("--lr", o.lr, "Adam learning rate (cosine to --lr-min)")->default_val(o.lr);
                              app.add_option("--lr-min", o.lr_min, "Learning rate at the last step")->default_val(o.lr_min);
                              app.add_option("--alpha", o.alpha, "Depth loss weight (1 - alpha: semantics)")->default_val(o.alpha);
                              CLI::Option* f_depth_scale = app.add_option("--depth-scale", o.depth_scale, "Depth L1 is on this times ln(1m/z)")->default_val(o.depth_scale);
                              app.add_option("--class-weights", o.class_weights, "none, sqrt, or w1,...,wC")->default_val(o.class_weights);
                              app.add_option("--scale-min", o.scale_min, "Scale augmentation lower bound")->default_val(o.scale_min);
                              app.add_option("--scale-max", o.scale_max, "Scale augmentation upper bound")->default_val(o.scale_max);
                              app.add_option("--jitter", o.jitter, "Colour jitter amplitude")->default_val(o.jitter);
                              app.add_flag("--no-flip", a->no_flip, "No horizontal flips");
                              app.add_flag("--channels-last", o.channels_last, "Train on channels-last (NHWC) tensors (CPU; faster, the same model to float rounding; docs/net.md)");
                              CLI::Option* f_hole = app.add_flag("--no-hole-prior", a->no_hole_prior, "Holes of the raw depth start from 3 m, not from its background fill");
                              CLI::Option* f_residual = app.add_flag("--no-residual", a->no_residual, "Depth head predicts depth outright (ablation)");
                              app.add_flag("--uncertainty", o.model.uncertainty, "Add the depth-uncertainty head (multitask; docs/net.md); with --init and --freeze encoder,semantics,depth only the head trains");
                              app.add_option("--uncertainty-kernel", o.model.uncertainty_kernel, "The uncertainty head's first convolution: 3 (3x3) or 1 (1x1)")->default_val(o.model.uncertainty_kernel);
                              app.add_option("--uncertainty-weight", o.uncertainty_weight, "Weight of the uncertainty head's Laplace NLL in the loss")->default_val(o.uncertainty_weight);
                              app.add_option("--cams", a->cams, "Left cameras used")->default_val(a->cams);
                              app.add_option("--seed", o.seed, "Seed of initialisation, data order and augmentation")->default_val(o.seed);
                              app.add_option("--checkpoint", o.checkpoint, "Checkpoint file (default <out>.ckpt)");
                              app.add_option("--checkpoint-minutes", o.checkpoint_minutes, "Minutes between checkpoints")->default_val(o.checkpoint_minutes);
                              app.add_flag("--resume", o.resume, "Continue from the checkpoint if it exists");
                              CLI::Option* f_threads = app.add_option("--threads", o.threads, "LibTorch threads (0 = all cores, shared among $LOCAL_WORLD_SIZE ranks)")->default_val(0);
                              app.add_option("--device", o.device, "cpu or cuda")->default_val("cpu");
                              app.add_option("--max-steps", o.max_steps, "Stop after this many steps in total, with a checkpoint (0 = off)")->default_val(0);
                              app.add_option("--val-every", o.val_every, "Validate every N epochs")->default_val(1);
                              CLI::Option* f_ndisp = app.add_option("--ndisp", o.raw.num_disparities, "Stereo disparities searched")->default_val(o.raw.num_disparities);
                              CLI::Option* f_sgbm_mode = app.add_option("--sgbm-mode", o.raw.sgbm_mode, "Raw depth: SGBM variant sgbm, hh, 3way or hh4 (docs/stereo.md; recorded in the model, which inference then uses)")->default_val(o.raw.sgbm_mode);
                              CLI::Option* f_gray = app.add_flag("--gray", o.raw.gray, "Raw depth: SGBM matches gray images (recorded in the model)");
                              CLI::Option* f_pad = app.add_flag("--sgbm-pad-left", o.raw.pad_left, "Raw depth: SGBM also matches the left border (recorded in the model; docs/stereo.md)");
                              app.add_flag("--quiet", a->quiet, "No progress lines");
                              CLI::Option* f_world = app.add_option("--world-size", o.dist.world_size, "Processes training together, data-parallel (default: $WORLD_SIZE or $SLURM_NTASKS, else 1)");
                              CLI::Option* f_rank = app.add_option("--rank", o.dist.rank, "This process's rank, 0..world-size-1; rank 0 writes every file (default: $RANK or $SLURM_PROCID)");
                              CLI::Option* f_init = app.add_option("--dist-init", o.dist.init, "Rendezvous: tcp://HOST:PORT (rank 0 listens there) or file:///shared/path (default: tcp://$MASTER_ADDR:$MASTER_PORT)");
                              app.add_option("--dist-backend", o.dist.backend, "gloo (CPU), nccl (CUDA builds with NCCL) or auto")->default_val(o.dist.backend);
                              app.add_option("--dist-timeout", o.dist.timeout_s, "Seconds a rank may go quiet before the others stop, naming it")->default_val(o.dist.timeout_s);
                              app.add_option("--bucket-mb", o.bucket_mb, "Gradient all-reduce bucket size in MB")->default_val(o.bucket_mb);
                              app.add_option("--batchnorm", o.batchnorm, "BatchNorm over ranks: sync (the global batch's statistics) or local (each rank's own)")->default_val(o.batchnorm);
                              return [=] {
                                a->given_work_size = f_work_size->count() > 0;
                                a->given_crop = f_crop->count() > 0;
                                a->given_depth_scale = f_depth_scale->count() > 0;
                                a->given_depth_input = f_depth_input->count() > 0;
                                a->given_ndisp = f_ndisp->count() > 0;
                                a->given_sgbm_mode = f_sgbm_mode->count() > 0;
                                a->given_gray = f_gray->count() > 0;
                                a->given_pad_left = f_pad->count() > 0;
                                a->given_width = f_width->count() > 0;
                                a->given_residual = f_residual->count() > 0;
                                a->given_hole_prior = f_hole->count() > 0;
                                a->given_world = f_world->count() > 0;
                                a->given_rank = f_rank->count() > 0;
                                a->given_init = f_init->count() > 0;
                                a->given_threads = f_threads->count() > 0;
                                return RunTrain(*a);
                              };
                            }});

}  // namespace
#endif  // GEOSEM_HAVE_TORCH
