// Training: the loss falls on a tiny generated set, a killed run resumes to the same weights as an
// uninterrupted one, bad data stops before training, and the stereo cache is used only when valid.
#include <gtest/gtest.h>
#include <cstdio>
#include "geosem/io/run_folder.h"
#include <torch/torch.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <thread>

#include "geosem/core/error.h"
#include "geosem/core/fs.h"
#include "geosem/core/testing.h"
#include "geosem/io/rdms.h"
#include "geosem/net/model_io.h"
#include "geosem/net/raw_depth.h"
#include "geosem/net/train.h"
#include "geosem/synth/synth.h"

namespace geosem::net {
namespace {

namespace fs = std::filesystem;

// A tiny garden: 2 rig positions, 160x120 images (cams 0 and 1 used).
std::string MakeSet(const std::string& root, int scene = 7) {
  synth::SynthOptions s;
  s.scene = scene;
  s.frames = 2;
  s.width = 160;
  s.height = 120;
  s.write_gt_model = false;
  s.show_progress = false;
  s.frame_step_m = 3.0;
  s.ao_samples = 0;
  synth::WriteSyntheticDataset(root, s);
  return root + "/" + s.SequenceName();
}

TrainOptions TinyOptions(const std::string& data, const std::string& out) {
  TrainOptions o;
  o.model.width = 0.0625;
  o.model.work_width = 80;
  o.model.work_height = 60;
  o.model.depth_input = "gt";
  o.raw.method = "gt";
  o.data = {data};
  o.cams = {0};
  o.epochs = 4;
  o.batch = 2;
  o.crop_width = 48;
  o.crop_height = 32;
  o.lr = 3e-3;
  o.out = out;
  o.progress = false;
  o.threads = 1;
  return o;
}

TEST(Train, LossFallsOnATinySet) {
  geosem::testing::TempDir dir("net_train_loss");
  const std::string seq = MakeSet(dir.path());
  TrainOptions o = TinyOptions(seq, dir.path() + "/m.pt");
  o.epochs = 30;
  o.batch = 1;  // 2 images -> 2 steps per epoch
  o.scale_min = o.scale_max = 1.0;
  o.jitter = 0;
  o.flip = false;
  const TrainResult r = Train(o);
  const auto h = nlohmann::json::parse(r.history_json);
  ASSERT_EQ(h.size(), 30u);
  const double first = (h[0]["loss"].get<double>() + h[1]["loss"].get<double>()) / 2;
  const double last = (h[28]["loss"].get<double>() + h[29]["loss"].get<double>()) / 2;
  EXPECT_LT(last, 0.8 * first) << "first " << first << " last " << last;
  EXPECT_LT(h[29]["sem_loss"].get<double>(), h[0]["sem_loss"].get<double>());
  EXPECT_TRUE(FileExists(o.out));
  EXPECT_TRUE(FileExists(o.out + ".train.json"));
  EXPECT_EQ(ReadModelFileInfo(o.out).config.work_width, 80);
}

// The uncertainty head trained alone on a frozen network (as the shipped head was): every weight
// the two files share stays bit-identical, and the head's likelihood improves.
TEST(Train, UncertaintyHeadTrainsAloneOnAFrozenNetwork) {
  geosem::testing::TempDir dir("net_train_unc");
  const std::string seq = MakeSet(dir.path());
  TrainOptions base = TinyOptions(seq, dir.path() + "/base.pt");
  base.epochs = 2;
  Train(base);
  TrainOptions o = TinyOptions(seq, dir.path() + "/unc.pt");
  o.init = base.out;
  o.model.uncertainty = true;
  o.freeze = {"encoder", "semantics", "depth"};
  o.epochs = 12;
  o.batch = 1;
  o.lr = 1e-2;
  o.scale_min = o.scale_max = 1.0;
  o.jitter = 0;
  o.flip = false;
  const TrainResult r = Train(o);
  const auto h = nlohmann::json::parse(r.history_json);
  ASSERT_EQ(h.size(), 12u);
  EXPECT_LT(h[11]["uncertainty_nll"].get<double>(), h[0]["uncertainty_nll"].get<double>() - 0.1);
  EXPECT_EQ(h[11]["depth_loss"].get<double>(), 0.0);  // the depth head is frozen: no depth loss
  const WeightDiff d = DiffModelFiles(base.out, o.out);
  EXPECT_EQ(d.max_abs, 0.0) << d.worst;
  EXPECT_GT(d.tensors, 50);
  EXPECT_TRUE(ReadModelFileInfo(o.out).config.uncertainty);
}

TEST(Train, KilledRunResumesToTheSameWeightsAndLearningRate) {
  geosem::testing::TempDir dir("net_train_resume");
  const std::string seq = MakeSet(dir.path());
  // Uninterrupted.
  TrainOptions a = TinyOptions(seq, dir.path() + "/a.pt");
  a.epochs = 3;
  a.batch = 1;
  const TrainResult ra = Train(a);
  EXPECT_EQ(ra.steps, 6);
  // Stopped mid-epoch (step 3 of 6), as a kill after a checkpoint would leave it, then resumed.
  TrainOptions b = TinyOptions(seq, dir.path() + "/b.pt");
  b.epochs = 3;
  b.batch = 1;
  b.max_steps = 3;
  const TrainResult rb1 = Train(b);
  EXPECT_EQ(rb1.steps, 3);
  EXPECT_FALSE(FileExists(b.out));  // no final model from a stopped run
  ASSERT_TRUE(FileExists(b.out + ".ckpt"));
  {
    torch::serialize::InputArchive ar;
    OpenArchive(ar, b.out + ".ckpt");
    c10::IValue st;
    ASSERT_TRUE(ar.try_read("train_state", st));
    const auto state = nlohmann::json::parse(st.toStringRef());
    EXPECT_EQ(state["global_step"], 3);
    EXPECT_EQ(state["epoch"], 1);
    EXPECT_EQ(state["step_in_epoch"], 1);
    // The stored learning rate is that of the last step taken (step index 2 of 6).
    EXPECT_DOUBLE_EQ(state["lr"].get<double>(), LearningRateAt(b, 2, 6));
  }
  b.max_steps = 0;
  b.resume = true;
  const TrainResult rb2 = Train(b);
  EXPECT_TRUE(rb2.resumed);
  EXPECT_EQ(rb2.steps, 6);
  EXPECT_DOUBLE_EQ(rb2.lr, ra.lr);
  Net na = LoadModelFile(a.out), nb = LoadModelFile(b.out);
  auto pa = na->named_parameters(), pb = nb->named_parameters();
  for (const auto& p : pa) EXPECT_TRUE(torch::equal(p.value(), pb[p.key()])) << p.key();
  auto ba = na->named_buffers(), bb = nb->named_buffers();
  for (const auto& p : ba) EXPECT_TRUE(torch::equal(p.value(), bb[p.key()])) << p.key();
  // Same per-epoch losses.
  const auto ha = nlohmann::json::parse(ra.history_json), hb = nlohmann::json::parse(rb2.history_json);
  ASSERT_EQ(ha.size(), hb.size());
  for (size_t i = 0; i < ha.size(); ++i) EXPECT_DOUBLE_EQ(ha[i]["loss"].get<double>(), hb[i]["loss"].get<double>());
  // Resuming with other settings is refused, naming the setting.
  TrainOptions c = b;
  c.lr = 1e-2;
  try {
    Train(c);
    FAIL() << "resume with another lr accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("'lr'"), std::string::npos) << e.what();
  }
}

TEST(Train, MissingLabelOrDepthStopsBeforeTraining) {
  geosem::testing::TempDir dir("net_train_missing");
  const std::string seq = MakeSet(dir.path());
  const std::string label = io::FramePath(seq, 0, 2, io::kLabelSuffix);
  fs::remove(label);
  TrainOptions o = TinyOptions(seq, dir.path() + "/m.pt");
  try {
    Train(o);
    FAIL() << "missing label accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(label), std::string::npos) << e.what();
  }
  EXPECT_FALSE(FileExists(o.out + ".ckpt"));
  const std::string depth = io::FramePath(seq, 0, 1, io::kDepthSuffix);
  fs::remove(depth);
  try {
    Train(o);
    FAIL() << "missing depth accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(depth), std::string::npos) << e.what();
  }
}

TEST(RawDepthCache, UsedOnlyWhenValid) {
  geosem::testing::TempDir dir("net_cache");
  const std::string dirseq = MakeSet(dir.path());
  const io::Sequence seq = io::Sequence::Open(dirseq);
  RawDepthOptions o;
  o.num_disparities = 32;
  const std::vector<std::pair<int, int>> jobs = {{0, 1}, {0, 2}};
  const auto first = CachedRawDepth(seq, jobs, o, false);
  const std::string cdir = RawDepthCacheDir(seq, o);
  ASSERT_TRUE(FileExists(cdir + "/manifest.json"));
  // Equal to a fresh computation.
  const auto direct = ComputeRawDepth(seq.LoadStereo(0, 1), o, "f1");
  EXPECT_TRUE(first[0] == direct);
  // Damaged: a plausible constant map in place of a cached file (issue 24: it was trained on) is
  // caught by its CRC-32 and recomputed.
  DepthImage sentinel(160, 120, 1.25f);
  const std::string f1 = cdir + "/" + io::FrameStem(0, 1) + io::kDepthSuffix;
  io::WriteDmap(f1, sentinel);
  EXPECT_TRUE(CachedRawDepth(seq, jobs, o, false)[0] == direct);
  EXPECT_TRUE(io::ReadDmap(f1, 160, 120, io::DepthRole::kPrediction) == direct);  // and rewritten
  // A second call reads the cache: a sentinel whose checksum the manifest records comes back.
  io::WriteDmap(f1, sentinel);
  {
    nlohmann::json m = nlohmann::json::parse(ReadFileText(cdir + "/manifest.json"));
    char crc[16];
    std::snprintf(crc, sizeof crc, "%08x", io::FileCrc32(f1));
    m["frames"][io::FrameStem(0, 1)]["crc32"] = crc;
    WriteFileAtomic(cdir + "/manifest.json", [&](std::ostream& os) { os << m.dump(1); });
  }
  EXPECT_TRUE(CachedRawDepth(seq, jobs, o, false)[0] == sentinel);
  // Stale: the source image changes (new mtime) -> recomputed, sentinel gone.
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  const std::string img = seq.Path(1, 1, io::kImageSuffix);
  fs::last_write_time(img, fs::file_time_type::clock::now());
  EXPECT_TRUE(CachedRawDepth(seq, jobs, o, false)[0] == direct);
  // Half-written: an entry not in the manifest (as a killed run leaves it) is recomputed.
  io::WriteDmap(f1, sentinel);
  WriteFileAtomic(cdir + "/manifest.json", [](std::ostream& os) { os << "{\"settings\": \"trunc"; });
  EXPECT_TRUE(CachedRawDepth(seq, jobs, o, false)[0] == direct);
  // Other settings use another folder.
  RawDepthOptions o2 = o;
  o2.num_disparities = 48;
  EXPECT_NE(RawDepthCacheDir(seq, o2), cdir);
}

}  // namespace
}  // namespace geosem::net
