// The distributed engine of `geosem train` (internal to net/: uses LibTorch and c10d).
//
// DistContext: one process's membership of a training group. Connect() runs the rendezvous
// (every rank joins the store; the world size and the training settings are compared there,
// so a missing rank, a duplicate rank or a rank started with other settings is one line naming
// it), starts a heartbeat (each rank bumps a counter in the store every 0.5 s) and builds the
// process group. Every failure of a collective is turned into one geosem::Error naming the ranks
// whose heartbeat stopped.
//
// GradientBuckets: DDP-style gradient averaging. Parameters are grouped into buckets of about
// `bucket_mb` in reverse order (the order backward produces them); a hook on each parameter copies
// its gradient into its bucket, and a full bucket is all-reduced asynchronously while backward
// goes on (buckets are launched strictly in index order, so every rank issues the same sequence of
// collectives). Finish() waits and writes the summed gradients back.
//
// SyncBatchNorm: while a SyncBatchNormScope is alive on the training thread, BatchNorm layers in
// training mode normalise with the mean and variance of the whole global batch (one all-reduce of
// per-channel sums in forward, one in backward), so N ranks of batch b compute what one process of
// batch N*b would, running statistics included.
#pragma once

#include <torch/torch.h>

#include <atomic>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <torch/csrc/distributed/c10d/ProcessGroup.hpp>
#include <torch/csrc/distributed/c10d/Store.hpp>

#include "geosem/net/distributed.h"

namespace geosem::net {

class DistContext {
 public:
  // Rendezvous and process group. `settings_json` (a JSON object) must be equal on every rank;
  // rank 0 names the first differing key. Throws geosem::Error (one line) on a bad address, a
  // timeout, a duplicate rank or differing settings.
  static std::unique_ptr<DistContext> Connect(const DistOptions& o, const std::string& settings_json);
  ~DistContext();
  // At the normal end, on every rank: the others tell rank 0 they are done before it (and the TCP
  // store it hosts) goes away. Not called on errors, so a failing rank stops at once.
  void Leave();

  int rank() const { return o_.rank; }
  int world() const { return o_.world_size; }
  const DistOptions& options() const { return o_; }

  // Blocking collectives (errors name the quiet rank; `what` says what was being done).
  void AllReduceSum(torch::Tensor& t, const char* what);
  void Broadcast(torch::Tensor& t, int root, const char* what);
  // Rank 0's bytes on every rank (e.g. a checkpoint file).
  std::string BroadcastBytes(const std::string& bytes_on_root, const char* what);
  // Waits until every rank has called it with the same name, for as long as the ranks still
  // waited for keep their heartbeat (rank 0 validating or saving for minutes is fine).
  void WaitAll(const std::string& name);

  // Async all-reduce (sum) of one tensor; Wait() rethrows as geosem::Error.
  struct Pending;
  std::shared_ptr<Pending> AllReduceSumAsync(torch::Tensor& t);
  void Wait(const std::shared_ptr<Pending>& p, const char* what);

  // Throws the one-line error for a failed collective (checks the heartbeats first).
  [[noreturn]] void FailCollective(const std::string& what, const std::string& detail);

  c10d::ProcessGroup& group() { return *pg_; }
  // Seconds spent blocked in collectives so far (BatchNorm statistics, gradients, losses).
  double wait_seconds() const { return wait_s_; }

 private:
  DistContext() = default;
  std::string QuietRanks();  // "rank 1" / "ranks 1, 3" whose heartbeat stopped; "" if none
  DistOptions o_;
  std::string where_;  // the rendezvous, for messages
  c10::intrusive_ptr<c10d::Store> store_, hb_store_;
  c10::intrusive_ptr<c10d::ProcessGroup> pg_;
  std::thread heartbeat_;
  std::atomic<bool> stop_{false};
  double wait_s_ = 0;
};

class GradientBuckets {
 public:
  GradientBuckets(DistContext& dist, const std::vector<torch::Tensor>& params, double bucket_mb = 4.0);
  ~GradientBuckets();  // removes the hooks
  GradientBuckets(const GradientBuckets&) = delete;
  GradientBuckets& operator=(const GradientBuckets&) = delete;
  void BeginStep();  // before backward
  void Finish();     // after backward: launch what is left, wait, write the summed gradients back
  size_t num_buckets() const { return buckets_.size(); }

 private:
  struct Slot {
    size_t bucket = 0;
    int64_t offset = 0;
  };
  struct Bucket {
    torch::Tensor flat;
    std::vector<size_t> params;
    size_t ready = 0;
    std::shared_ptr<DistContext::Pending> pending;
  };
  void OnGrad(size_t i, const torch::Tensor& g);
  void LaunchReady();
  DistContext& dist_;
  std::vector<torch::Tensor> params_;
  std::vector<Slot> slots_;
  std::vector<char> fired_;
  std::vector<Bucket> buckets_;
  std::vector<unsigned> hooks_;
  bool active_ = false;
  size_t next_launch_ = 0;
};

// BatchNorm over the global batch while alive on this thread (nests; nullptr: local BatchNorm).
class SyncBatchNormScope {
 public:
  explicit SyncBatchNormScope(DistContext* dist);
  ~SyncBatchNormScope();

 private:
  DistContext* previous_;
};

// What the networks call instead of bn(x): the synchronised form inside a SyncBatchNormScope
// when the layer is training, else the layer's own forward.
torch::Tensor ApplyBatchNorm(torch::nn::BatchNorm2dImpl& bn, const torch::Tensor& x);

}  // namespace geosem::net
