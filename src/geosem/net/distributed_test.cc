// Data-parallel training's arithmetic, against one process on the whole batch: two ranks (two
// threads of this process, Gloo over loopback, a FileStore rendezvous) with half the batch each
// compute the same gradients and BatchNorm statistics as one network on the full batch, through
// synchronised BatchNorm, the gradient buckets and the global-batch loss normalisation. Without
// synchronised BatchNorm they do not (the check can fail). And the settings check, the launcher
// environment and the rendezvous errors.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <thread>

#include "geosem/core/error.h"
#include "geosem/core/testing.h"
#include "geosem/net/distributed_impl.h"
#include "geosem/net/model.h"
#include "geosem/net/model_io.h"

namespace geosem::net {
namespace {

namespace fs = std::filesystem;

// `stmt` throws a geosem::Error whose one-line message contains `part`.
#define EXPECT_THROW_MSG(stmt, part)                                                   \
  do {                                                                                 \
    try {                                                                              \
      stmt;                                                                            \
      ADD_FAILURE() << "no error from " #stmt;                                         \
    } catch (const Error& e) {                                                         \
      EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();      \
      EXPECT_EQ(std::string(e.what()).find('\n'), std::string::npos) << e.what();     \
    }                                                                                  \
  } while (0)

ModelConfig TinyConfig() {
  ModelConfig c;
  c.width = 0.0625;
  c.work_width = 48;
  c.work_height = 32;
  c.depth_input = "gt";
  return c;
}

struct Inputs {
  torch::Tensor rgb, depth, target, weight;
};

Inputs MakeInputs(int n) {
  torch::manual_seed(11);
  Inputs in;
  in.rgb = torch::rand({n, 3, 32, 48});
  in.depth = torch::rand({n, 2, 32, 48});
  in.target = torch::randint(0, 9, {n, 32, 48}, torch::kInt64);
  in.target.index_put_({in.target == 8}, -100);  // some ignored pixels
  in.weight = torch::rand({n, 1, 32, 48}).gt(0.3).to(torch::kFloat32);  // a depth mask
  // In float64: what is compared is the arithmetic, not float32's summation order. In float32 the
  // same comparison differs by up to 2e-2 relative, in BatchNorm weights' gradients: sums of
  // thousands of cancelling terms, accumulated in double by the synchronised BatchNorm and in
  // float by LibTorch's. In float64 the two agree to 1e-13.
  in.rgb = in.rgb.to(torch::kDouble);
  in.depth = in.depth.to(torch::kDouble);
  in.weight = in.weight.to(torch::kDouble);
  return in;
}

// The training loss's form: sums over this batch's pixels divided by the global batch's counts.
torch::Tensor Loss(const NetOutput& out, const Inputs& in, double n_depth, double n_sem) {
  namespace F = torch::nn::functional;
  const torch::Tensor ld = (out.depth_head.tanh() * in.weight).sum() / n_depth;
  const torch::Tensor lc =
      F::cross_entropy(out.logits, in.target, F::CrossEntropyFuncOptions().ignore_index(-100).reduction(torch::kSum)) / n_sem;
  return 0.5 * ld + 0.5 * lc;
}

Inputs Slice(const Inputs& in, int64_t a, int64_t b) {
  return {in.rgb.slice(0, a, b), in.depth.slice(0, a, b), in.target.slice(0, a, b), in.weight.slice(0, a, b)};
}

struct Grads {
  std::map<std::string, torch::Tensor> g, buffers;
};

Grads Collect(const Net& net) {
  Grads r;
  for (const auto& kv : net->named_parameters()) r.g[kv.key()] = kv.value().grad().clone();
  for (const auto& kv : net->named_buffers()) r.buffers[kv.key()] = kv.value().clone();
  return r;
}

// Largest per-tensor max|a - b| / max|a| over the gradients (and over the BatchNorm buffers).
double MaxRelative(const std::map<std::string, torch::Tensor>& a, const std::map<std::string, torch::Tensor>& b) {
  double worst = 0;
  for (const auto& [k, x] : a) {
    const torch::Tensor y = b.at(k);
    const double scale = x.to(torch::kDouble).abs().max().item<double>();
    const double d = (x.to(torch::kDouble) - y.to(torch::kDouble)).abs().max().item<double>();
    if (scale > 0 && d / scale > worst) {
      worst = d / scale;
      if (std::getenv("GEOSEM_TEST_VERBOSE")) std::printf("  %s: max |a| %.3g, max |a - b| %.3g\n", k.c_str(), scale, d);
    }
  }
  return worst;
}

// One rank of a world that meets at a FileStore.
DistOptions FileRank(int world, int rank, const std::string& store_file, double timeout_s) {
  DistOptions o;
  o.world_size = world;
  o.rank = rank;
  o.init = "file://" + store_file;
  o.timeout_s = timeout_s;
  return o;
}

// Two ranks on half the batch each (float64); returns rank 0's gradients (after the bucketed sum) and buffers.
Grads TwoRanks(const Net& reference_init, const Inputs& in, bool sync_bn, const std::string& store_file, Grads* rank1) {
  const int64_t half = in.rgb.size(0) / 2;
  Grads out[2];
  std::string errors[2];
  auto run = [&](int rank) {
    try {
      auto dist = DistContext::Connect(FileRank(2, rank, store_file, 30), R"({"same": true})");
      Net net = MakeNet(TinyConfig());
      net->to(torch::kDouble);
      CopyWeights(reference_init, net);
      net->train();
      const Inputs mine = Slice(in, rank * half, (rank + 1) * half);
      // Global counts, as the trainer all-reduces them.
      torch::Tensor counts = torch::tensor({mine.weight.sum().item<double>(), (mine.target != -100).sum().item<double>()},
                                           torch::kDouble);
      dist->AllReduceSum(counts, "counts");
      std::vector<torch::Tensor> params;
      for (auto& p : net->parameters()) params.push_back(p);
      GradientBuckets buckets(*dist, params, /*bucket_mb=*/0.02);  // many buckets
      EXPECT_GT(buckets.num_buckets(), 3u);
      SyncBatchNormScope scope(sync_bn ? dist.get() : nullptr);
      const NetOutput o2 = net->forward(mine.rgb, mine.depth);
      torch::Tensor loss = Loss(o2, mine, counts[0].item<double>(), counts[1].item<double>());
      buckets.BeginStep();
      loss.backward();
      buckets.Finish();
      out[rank] = Collect(net);
      dist->Leave();
    } catch (const std::exception& e) {
      errors[rank] = e.what();
    }
  };
  std::thread t0(run, 0), t1(run, 1);
  t0.join();
  t1.join();
  EXPECT_EQ(errors[0], "");
  EXPECT_EQ(errors[1], "");
  if (rank1) *rank1 = out[1];
  return out[0];
}

class Distributed : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!HaveDistributed()) GTEST_SKIP() << "built without Gloo";
    torch::set_num_threads(1);
    tmp_ = std::make_unique<testing::TempDir>("dist");
    dir_ = tmp_->path();
  }
  std::unique_ptr<testing::TempDir> tmp_;
  std::string dir_;
};

TEST_F(Distributed, TwoRanksOfHalfTheBatchGiveTheFullBatchsGradients) {
  const Inputs in = MakeInputs(4);
  torch::manual_seed(5);
  Net ref = MakeNet(TinyConfig());
  ref->to(torch::kDouble);
  Net init = MakeNet(TinyConfig());
  init->to(torch::kDouble);
  CopyWeights(ref, init);
  ref->train();
  const NetOutput o = ref->forward(in.rgb, in.depth);
  Loss(o, in, in.weight.sum().item<double>(), (in.target != -100).sum().item<double>()).backward();
  const Grads want = Collect(ref);

  Grads r1;
  const Grads got = TwoRanks(init, in, /*sync_bn=*/true, dir_ + "/store_sync", &r1);
  ASSERT_EQ(got.g.size(), want.g.size());
  const double rel = MaxRelative(want.g, got.g);
  std::printf("gradients, synchronised BatchNorm: max relative difference %.3g\n", rel);
  EXPECT_LT(rel, 1e-9);
  // Both ranks hold the same summed gradients and the same BatchNorm statistics.
  EXPECT_EQ(MaxRelative(got.g, r1.g), 0.0);
  EXPECT_EQ(MaxRelative(got.buffers, r1.buffers), 0.0);
  // The running statistics are the full batch's (the unbiased variance over both halves).
  const double brel = MaxRelative(want.buffers, got.buffers);
  std::printf("BatchNorm running statistics: max relative difference %.3g\n", brel);
  EXPECT_LT(brel, 1e-9);

  // Per-rank BatchNorm normalises each half by its own statistics: another gradient.
  const Grads local = TwoRanks(init, in, /*sync_bn=*/false, dir_ + "/store_local", nullptr);
  const double lrel = MaxRelative(want.g, local.g);
  std::printf("gradients, per-rank BatchNorm: max relative difference %.3g\n", lrel);
  EXPECT_GT(lrel, 1e-3);
}

TEST_F(Distributed, RanksWithOtherSettingsAreRefusedNamingTheSetting) {
  std::string errors[2];
  auto run = [&](int rank) {
    try {
      auto d = DistContext::Connect(FileRank(2, rank, dir_ + "/store_settings", 20), rank == 0 ? R"({"epochs": 2, "seed": 1})" : R"({"epochs": 3, "seed": 1})");
    } catch (const Error& e) {
      errors[rank] = e.what();
    }
  };
  std::thread t0(run, 0), t1(run, 1);
  t0.join();
  t1.join();
  for (const auto& e : errors) {
    EXPECT_NE(e.find("rank 1 was started with other training settings than rank 0: 'epochs' is 3 there, 2 on rank 0"),
              std::string::npos)
        << e;
    EXPECT_EQ(e.find('\n'), std::string::npos) << e;
  }
}

TEST_F(Distributed, AMissingRankIsNamedAfterTheTimeout) {
  try {
    DistContext::Connect(FileRank(3, 0, dir_ + "/store_missing", 1), "{}");
    FAIL() << "connected alone";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("only 1 of 3 ranks joined within 1 s (missing: ranks 1, 2"), std::string::npos)
        << e.what();
  }
}

TEST(DistOptions, FlagsWinOverTheLauncherEnvironment) {
  const std::map<std::string, std::string> env = {
      {"WORLD_SIZE", "4"}, {"RANK", "3"}, {"MASTER_ADDR", "node7"}, {"MASTER_PORT", "29511"}};
  auto get = [&](const char* k) -> const char* {
    auto it = env.find(k);
    return it == env.end() ? nullptr : it->second.c_str();
  };
  DistOptions d = ResolveDistOptions(DistOptions(), false, false, false, get);
  EXPECT_EQ(d.world_size, 4);
  EXPECT_EQ(d.rank, 3);
  EXPECT_EQ(d.init, "tcp://node7:29511");
  DistOptions f;
  f.world_size = 2;
  f.rank = 1;
  f.init = "file:///tmp/x";
  d = ResolveDistOptions(f, true, true, true, get);
  EXPECT_EQ(d.world_size, 2);
  EXPECT_EQ(d.rank, 1);
  EXPECT_EQ(d.init, "file:///tmp/x");
  // Slurm: SLURM_NTASKS / SLURM_PROCID, the port defaults to 29500.
  const std::map<std::string, std::string> slurm = {{"SLURM_NTASKS", "8"}, {"SLURM_PROCID", "5"}, {"MASTER_ADDR", "n1"}};
  d = ResolveDistOptions(DistOptions(), false, false, false, [&](const char* k) -> const char* {
    auto it = slurm.find(k);
    return it == slurm.end() ? nullptr : it->second.c_str();
  });
  EXPECT_EQ(d.world_size, 8);
  EXPECT_EQ(d.rank, 5);
  EXPECT_EQ(d.init, "tcp://n1:29500");
  // Bad values are one line naming the variable or flag.
  EXPECT_THROW_MSG(ResolveDistOptions(DistOptions(), false, false, false,
                                      [](const char* k) -> const char* { return std::string(k) == "WORLD_SIZE" ? "two" : nullptr; }),
                   "WORLD_SIZE='two' is not a whole number");
  DistOptions bad;
  bad.world_size = 2;
  bad.rank = 2;
  bad.init = "tcp://h:1";
  EXPECT_THROW_MSG(bad.Check(), "--rank 2 is outside 0..1");
  bad.rank = 0;
  bad.init = "tcp://h";
  EXPECT_THROW_MSG(bad.Check(), "give tcp://HOST:PORT");
  bad.init = "udp://h:1";
  EXPECT_THROW_MSG(bad.Check(), "must be tcp://HOST:PORT or file:///path");
}

}  // namespace
}  // namespace geosem::net
