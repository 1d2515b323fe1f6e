#include "geosem/net/distributed.h"

#include <torch/csrc/distributed/c10d/FileStore.hpp>
#include <torch/csrc/distributed/c10d/PrefixStore.hpp>
#include <torch/csrc/distributed/c10d/TCPStore.hpp>
#include <torch/csrc/distributed/c10d/Work.hpp>

#if __has_include(<gloo/algorithm.h>)
#include <torch/csrc/distributed/c10d/ProcessGroupGloo.hpp>
#define GEOSEM_HAVE_GLOO 1
#endif
#if defined(GEOSEM_NCCL) && defined(USE_C10D_NCCL)
#include <torch/csrc/distributed/c10d/ProcessGroupNCCL.hpp>
#define GEOSEM_HAVE_NCCL 1
#endif

#include <chrono>
#include <cstdlib>
#include <nlohmann/json.hpp>
#include <thread>

#include "geosem/core/error.h"
#include "geosem/core/timing.h"
#include "geosem/net/distributed_impl.h"
#include "geosem/net/model_io.h"

// Debian's LibTorch logs through glog: c10d's socket code would print its own multi-line
// complaints (and glog's "Logging before InitGoogleLogging" banner) before geosem's one line.
// A weak reference, so a LibTorch without glog (the PyTorch wheel's) links too.
namespace fLI {
extern int FLAGS_minloglevel __attribute__((weak));
}  // namespace fLI

namespace geosem::net {

namespace {

// Only fatal glog messages from here on (geosem's errors say what happened in one line).
void QuietTorchLogging() {
  if (&fLI::FLAGS_minloglevel != nullptr) fLI::FLAGS_minloglevel = 3;
}

using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;

std::string Str(const std::vector<uint8_t>& v) { return std::string(v.begin(), v.end()); }
std::vector<uint8_t> Bytes(const std::string& s) { return std::vector<uint8_t>(s.begin(), s.end()); }

std::string FirstLine(const std::exception& e) { return net::FirstLine(e.what()); }

std::string ListRanks(const std::vector<int>& r) {
  std::string s = r.size() == 1 ? "rank " : "ranks ";
  for (size_t i = 0; i < r.size(); ++i) s += (i ? ", " : "") + std::to_string(r[i]);
  return s;
}

constexpr double kHeartbeatSeconds = 0.5;
// A rank whose heartbeat has not moved for this long is taken for dead (or stopped).
constexpr double kQuietSeconds = 10.0;

}  // namespace

bool HaveDistributed() {
#ifdef GEOSEM_HAVE_GLOO
  return true;
#else
  return false;
#endif
}

bool HaveNccl() {
#ifdef GEOSEM_HAVE_NCCL
  return true;
#else
  return false;
#endif
}

void DistOptions::Check() const {
  GEOSEM_CHECK(world_size >= 1, "--world-size must be >= 1, got ", world_size);
  GEOSEM_CHECK(rank >= 0 && rank < world_size, "--rank ", rank, " is outside 0..", world_size - 1,
               " (--world-size ", world_size, ")");
  GEOSEM_CHECK(backend == "auto" || backend == "gloo" || backend == "nccl", "--dist-backend '", backend,
               "': must be gloo, nccl or auto");
  GEOSEM_CHECK(timeout_s > 0, "--dist-timeout must be > 0 seconds, got ", timeout_s);
  if (!active()) return;
  GEOSEM_CHECK(!init.empty(), "--world-size ", world_size,
               " needs --dist-init tcp://HOST:PORT or file:///shared/path (or MASTER_ADDR / MASTER_PORT)");
  GEOSEM_CHECK(init.rfind("tcp://", 0) == 0 || init.rfind("file://", 0) == 0, "--dist-init '", init,
               "': must be tcp://HOST:PORT or file:///path");
  if (init.rfind("tcp://", 0) == 0) {
    const std::string hp = init.substr(6);
    const size_t colon = hp.rfind(':');
    GEOSEM_CHECK(colon != std::string::npos && colon > 0 && colon + 1 < hp.size(), "--dist-init '", init,
                 "': give tcp://HOST:PORT");
    char* end = nullptr;
    const long port = std::strtol(hp.c_str() + colon + 1, &end, 10);
    GEOSEM_CHECK(*end == 0 && port >= 1 && port <= 65535, "--dist-init '", init, "': port must be 1..65535");
  } else {
    GEOSEM_CHECK(init.size() > 7 && init[7] == '/', "--dist-init '", init, "': give file:///absolute/path");
  }
  GEOSEM_CHECK(HaveDistributed(), "--world-size ", world_size,
               ": this geosem was built without Gloo (libgloo-dev; scripts/install-deps.sh installs it)");
  GEOSEM_CHECK(backend != "nccl" || HaveNccl(),
               "--dist-backend nccl: this geosem was built without NCCL (a CUDA LibTorch and -DGEOSEM_NCCL=ON)");
}

DistOptions ResolveDistOptions(DistOptions o, bool given_world, bool given_rank, bool given_init,
                               const std::function<const char*(const char*)>& getenv_fn) {
  auto env = [&](const char* k) -> std::string {
    const char* v = getenv_fn ? getenv_fn(k) : std::getenv(k);
    return v ? std::string(v) : std::string();
  };
  auto to_int = [&](const std::string& v, const char* name) {
    char* end = nullptr;
    const long x = std::strtol(v.c_str(), &end, 10);
    GEOSEM_CHECK(!v.empty() && *end == 0, "environment variable ", name, "='", v, "' is not a whole number");
    return int(x);
  };
  std::string world = env("WORLD_SIZE"), rank = env("RANK");
  const char* world_name = "WORLD_SIZE";
  const char* rank_name = "RANK";
  if (world.empty() && !env("SLURM_NTASKS").empty()) {
    world = env("SLURM_NTASKS");
    world_name = "SLURM_NTASKS";
  }
  if (rank.empty() && !env("SLURM_PROCID").empty()) {
    rank = env("SLURM_PROCID");
    rank_name = "SLURM_PROCID";
  }
  if (!given_world && !world.empty()) o.world_size = to_int(world, world_name);
  if (!given_rank && !rank.empty()) o.rank = to_int(rank, rank_name);
  if (!given_init && o.world_size > 1 && !env("MASTER_ADDR").empty()) {
    const std::string port = env("MASTER_PORT");
    o.init = "tcp://" + env("MASTER_ADDR") + ":" + (port.empty() ? "29500" : port);
  }
  return o;
}

// ---- DistContext

struct DistContext::Pending {
  c10::intrusive_ptr<c10d::Work> work;
};

std::unique_ptr<DistContext> DistContext::Connect(const DistOptions& o, const std::string& settings_json) {
  o.Check();
  QuietTorchLogging();
  std::unique_ptr<DistContext> d(new DistContext());
  d->o_ = o;
  d->where_ = o.init;
  const milliseconds timeout(int64_t(o.timeout_s * 1000));
  const std::string tag = "rank " + std::to_string(o.rank) + " of " + std::to_string(o.world_size);
  // ---- The store.
  if (o.init.rfind("tcp://", 0) == 0) {
    const std::string hp = o.init.substr(6);
    const size_t colon = hp.rfind(':');
    std::string host = hp.substr(0, colon);
    if (host.size() > 2 && host.front() == '[' && host.back() == ']') host = host.substr(1, host.size() - 2);
    const auto port = uint16_t(std::atoi(hp.c_str() + colon + 1));
    c10d::TCPStoreOptions so;
    so.port = port;
    // Under torchrun the agent already hosts the store at MASTER_ADDR:MASTER_PORT: every rank joins
    // it as a client.
    const char* agent = std::getenv("TORCHELASTIC_USE_AGENT_STORE");
    so.isServer = o.rank == 0 && !(agent && std::string(agent) == "True");
    so.waitWorkers = false;
    so.timeout = timeout;
    try {
      d->store_ = c10::make_intrusive<c10d::TCPStore>(host, so);
      so.isServer = false;
      d->hb_store_ = c10::make_intrusive<c10d::TCPStore>(host, so);
    } catch (const std::exception& e) {
      if (o.rank == 0)
        Fail("--dist-init ", o.init, ": rank 0 cannot host the rendezvous on port ", port, " (", FirstLine(e), ")");
      Fail("--dist-init ", o.init, ": ", tag, " found no rendezvous there within ", o.timeout_s,
           " s (is rank 0 running, and the address reachable?): ", FirstLine(e));
    }
  } else {
    const std::string path = o.init.substr(7);
    try {
      d->store_ = c10::make_intrusive<c10d::FileStore>(path, o.world_size);
      d->store_->setTimeout(timeout);
      d->hb_store_ = d->store_;  // FileStore locks its file per operation
    } catch (const std::exception& e) {
      Fail("--dist-init ", o.init, ": cannot use the rendezvous file: ", FirstLine(e));
    }
  }
  // Keys of this attempt only (torchrun's restarts reuse the agent's store).
  {
    const char* restart = std::getenv("TORCHELASTIC_RESTART_COUNT");
    const std::string prefix = std::string("attempt-") + (restart ? restart : "0");
    const bool shared = d->hb_store_ == d->store_;
    d->store_ = c10::make_intrusive<c10d::PrefixStore>(prefix, d->store_);
    if (shared) d->hb_store_ = d->store_;
    else d->hb_store_ = c10::make_intrusive<c10d::PrefixStore>(prefix, d->hb_store_);
  }
  c10d::Store& st = *d->store_;
  const std::string rank_key = "geosem/rank/" + std::to_string(o.rank);
  // Something answers at the address: it must be a geosem rank 0's store (rank 0 signs it).
  const std::string kMagic = "geosem-rendezvous-1";
  try {
    if (o.rank == 0) {
      st.set("geosem/magic", Bytes(kMagic));
    } else {
      st.wait({"geosem/magic"}, timeout);
      GEOSEM_CHECK(Str(st.get("geosem/magic")) == kMagic, "wrong signature");
    }
  } catch (const std::exception& e) {
    Fail("--dist-init ", o.init, ": ", tag, " reached the address, but no geosem rank 0 answered there within ", o.timeout_s,
         " s (", FirstLine(e), ")");
  }
  try {
    // ---- Join: each rank once, all of them within the timeout.
    GEOSEM_CHECK(st.add(rank_key, 1) == 1, "--dist-init ", o.init, ": rank ", o.rank,
                 " joined twice (two processes were started with --rank ", o.rank,
                 o.init.rfind("file://", 0) == 0 ? ", or the file is left from an earlier run: give a fresh one)" : ")");
    st.add("geosem/joined", 1);
    d->heartbeat_ = std::thread([dp = d.get()] {
      const std::string key = "geosem/hb/" + std::to_string(dp->o_.rank);
      while (!dp->stop_) {
        try {
          dp->hb_store_->add(key, 1);
        } catch (...) {
          // the store is gone (rank 0 stopped): the next collective says so
        }
        for (int i = 0; i < 10 && !dp->stop_; ++i) std::this_thread::sleep_for(milliseconds(int(kHeartbeatSeconds * 100)));
      }
    });
    const auto deadline = Clock::now() + timeout;
    while (st.add("geosem/joined", 0) < o.world_size) {
      if (Clock::now() > deadline) {
        std::vector<int> missing;
        for (int r = 0; r < o.world_size; ++r)
          if (!st.check({"geosem/rank/" + std::to_string(r)})) missing.push_back(r);
        Fail("--dist-init ", o.init, ": only ", o.world_size - int(missing.size()), " of ", o.world_size,
             " ranks joined within ", o.timeout_s, " s (missing: ", ListRanks(missing),
             "; is --world-size right, and was every rank started?)");
      }
      std::this_thread::sleep_for(milliseconds(50));
    }
    // ---- Same settings everywhere (rank 0 compares and posts the verdict).
    st.set("geosem/settings/" + std::to_string(o.rank), Bytes(settings_json));
    if (o.rank == 0) {
      const nlohmann::json mine = nlohmann::json::parse(settings_json);
      std::string verdict;
      for (int r = 1; r < o.world_size && verdict.empty(); ++r) {
        const nlohmann::json theirs = nlohmann::json::parse(Str(st.get("geosem/settings/" + std::to_string(r))));
        std::vector<std::string> keys;
        for (auto it = mine.begin(); it != mine.end(); ++it) keys.push_back(it.key());
        for (auto it = theirs.begin(); it != theirs.end(); ++it)
          if (!mine.contains(it.key())) keys.push_back(it.key());
        for (const auto& k : keys) {
          const std::string a = mine.contains(k) ? mine[k].dump() : "absent", b = theirs.contains(k) ? theirs[k].dump() : "absent";
          if (a != b) {
            verdict = "rank " + std::to_string(r) + " was started with other training settings than rank 0: '" + k +
                      "' is " + b + " there, " + a + " on rank 0";
            break;
          }
        }
      }
      st.set("geosem/verdict", Bytes(verdict.empty() ? std::string("ok") : verdict));
      GEOSEM_CHECK(verdict.empty(), verdict);
    } else {
      const std::string verdict = Str(st.get("geosem/verdict"));
      GEOSEM_CHECK(verdict == "ok", verdict);
    }
  } catch (const Error&) {
    d->stop_ = true;
    if (d->heartbeat_.joinable()) d->heartbeat_.join();
    throw;
  } catch (const std::exception& e) {
    d->stop_ = true;
    if (d->heartbeat_.joinable()) d->heartbeat_.join();
    Fail("--dist-init ", o.init, ": rendezvous of ", tag, " failed: ", FirstLine(e));
  }
  // ---- The process group.
  const auto prefixed = c10::make_intrusive<c10d::PrefixStore>("pg", d->store_);
  const bool nccl = o.backend == "nccl";
  try {
#ifdef GEOSEM_HAVE_NCCL
    if (nccl) {
      auto opts = c10d::ProcessGroupNCCL::Options::create();
      opts->timeout = timeout;
      d->pg_ = c10::make_intrusive<c10d::ProcessGroupNCCL>(prefixed, o.rank, o.world_size, opts);
    }
#endif
#ifdef GEOSEM_HAVE_GLOO
    if (!nccl) {
      auto opts = c10d::ProcessGroupGloo::Options::create(timeout);
      const char* ifname = std::getenv("GLOO_SOCKET_IFNAME");
      opts->devices.push_back(ifname && *ifname ? c10d::ProcessGroupGloo::createDeviceForInterface(ifname)
                                                : c10d::ProcessGroupGloo::createDefaultDevice());
      d->pg_ = c10::make_intrusive<c10d::ProcessGroupGloo>(prefixed, o.rank, o.world_size, opts);
    }
#endif
  } catch (const std::exception& e) {
    d->FailCollective("building the process group", FirstLine(e));
  }
  GEOSEM_CHECK(d->pg_, "distributed training: no process group backend for '", o.backend, "' in this build");
  return d;
}

void DistContext::Leave() {
  // Rank 0 hosts the TCP store: let the others leave first so none of them loses it mid-call.
  if (pg_ && store_) {
    try {
      if (o_.rank != 0) {
        store_->add("geosem/left", 1);
      } else {
        const auto deadline = Clock::now() + std::chrono::seconds(5);
        while (store_->add("geosem/left", 0) < o_.world_size - 1 && Clock::now() < deadline)
          std::this_thread::sleep_for(milliseconds(20));
      }
    } catch (...) {
    }
  }
}

DistContext::~DistContext() {
  stop_ = true;
  if (heartbeat_.joinable()) heartbeat_.join();
  pg_.reset();
  hb_store_.reset();
  store_.reset();
}

std::string DistContext::QuietRanks() {
  std::vector<int64_t> before(o_.world_size), after(o_.world_size);
  try {
    for (int r = 0; r < o_.world_size; ++r) before[r] = hb_store_->add("geosem/hb/" + std::to_string(r), 0);
    std::this_thread::sleep_for(milliseconds(int(kHeartbeatSeconds * 5000)));
    for (int r = 0; r < o_.world_size; ++r) after[r] = hb_store_->add("geosem/hb/" + std::to_string(r), 0);
  } catch (const std::exception&) {
    return o_.init.rfind("tcp://", 0) == 0 ? "rank 0 stopped (the rendezvous it hosts no longer answers)" : "";
  }
  std::vector<int> quiet;
  for (int r = 0; r < o_.world_size; ++r)
    if (r != o_.rank && after[r] == before[r]) quiet.push_back(r);
  return quiet.empty() ? "" : ListRanks(quiet) + " stopped (no heartbeat for " + std::to_string(int(kHeartbeatSeconds * 5)) + " s)";
}

void DistContext::FailCollective(const std::string& what, const std::string& detail) {
  const std::string quiet = QuietRanks();
  if (!quiet.empty())
    Fail("distributed training: ", quiet, " while rank ", o_.rank, " was ", what, "; stopping (", detail, ")");
  Fail("distributed training: rank ", o_.rank, " failed while ", what, ": ", detail);
}

void DistContext::AllReduceSum(torch::Tensor& t, const char* what) { Wait(AllReduceSumAsync(t), what); }

std::shared_ptr<DistContext::Pending> DistContext::AllReduceSumAsync(torch::Tensor& t) {
  auto p = std::make_shared<Pending>();
  std::vector<at::Tensor> v{t};
  try {
    p->work = pg_->allreduce(v);
  } catch (const std::exception& e) {
    FailCollective("starting an all-reduce", FirstLine(e));
  }
  return p;
}

void DistContext::Wait(const std::shared_ptr<Pending>& p, const char* what) {
  Stopwatch sw;
  try {
    p->work->wait();
  } catch (const std::exception& e) {
    FailCollective(what, FirstLine(e));
  }
  wait_s_ += sw.ElapsedSeconds();
}

void DistContext::Broadcast(torch::Tensor& t, int root, const char* what) {
  std::vector<at::Tensor> v{t};
  c10d::BroadcastOptions bo;
  bo.rootRank = root;
  try {
    pg_->broadcast(v, bo)->wait();
  } catch (const std::exception& e) {
    FailCollective(what, FirstLine(e));
  }
}

std::string DistContext::BroadcastBytes(const std::string& bytes, const char* what) {
  torch::Tensor n = torch::tensor({int64_t(o_.rank == 0 ? bytes.size() : 0)}, torch::kInt64);
  Broadcast(n, 0, what);
  const int64_t size = n.item<int64_t>();
  if (size == 0) return {};
  torch::Tensor data = o_.rank == 0 ? torch::from_blob(const_cast<char*>(bytes.data()), {size}, torch::kUInt8).clone()
                                    : torch::empty({size}, torch::kUInt8);
  Broadcast(data, 0, what);
  return std::string(reinterpret_cast<const char*>(data.data_ptr<uint8_t>()), size_t(size));
}

void DistContext::WaitAll(const std::string& name) {
  const std::string key = "geosem/wait/" + name;
  try {
    store_->add(key, 1);
    std::vector<int64_t> last(o_.world_size, -1);
    std::vector<Clock::time_point> moved(o_.world_size, Clock::now());
    while (store_->add(key, 0) < o_.world_size) {
      std::this_thread::sleep_for(milliseconds(50));
      for (int r = 0; r < o_.world_size; ++r) {
        const int64_t hb = hb_store_->add("geosem/hb/" + std::to_string(r), 0);
        if (hb != last[r]) {
          last[r] = hb;
          moved[r] = Clock::now();
        } else if (r != o_.rank && std::chrono::duration<double>(Clock::now() - moved[r]).count() > kQuietSeconds) {
          Fail("distributed training: rank ", r, " stopped (no heartbeat for ", kQuietSeconds, " s) while rank ", o_.rank,
               " waited for every rank at '", name, "'; stopping");
        }
      }
    }
  } catch (const Error&) {
    throw;
  } catch (const std::exception& e) {
    FailCollective("waiting for every rank at '" + name + "'", FirstLine(e));
  }
}

// ---- GradientBuckets

GradientBuckets::GradientBuckets(DistContext& dist, const std::vector<torch::Tensor>& params, double bucket_mb)
    : dist_(dist), params_(params), slots_(params.size()), fired_(params.size(), 0) {
  const int64_t cap = std::max<int64_t>(1, int64_t(bucket_mb * 1024 * 1024 / 4));
  // Reverse order: backward produces the last layers' gradients first.
  int64_t fill = cap;
  for (size_t k = params_.size(); k-- > 0;) {
    const int64_t n = params_[k].numel();
    if (buckets_.empty() || fill + n > cap) {
      buckets_.emplace_back();
      fill = 0;
    }
    Bucket& b = buckets_.back();
    slots_[k] = {buckets_.size() - 1, fill};
    b.params.push_back(k);
    fill += n;
  }
  for (auto& b : buckets_) {
    int64_t n = 0;
    for (size_t k : b.params) n += params_[k].numel();
    b.flat = torch::zeros({n}, params_[b.params[0]].options().requires_grad(false));
  }
  for (size_t k = 0; k < params_.size(); ++k)
    hooks_.push_back(params_[k].register_hook([this, k](torch::Tensor g) { OnGrad(k, g); }));
}

GradientBuckets::~GradientBuckets() {
  for (size_t k = 0; k < params_.size(); ++k) params_[k].remove_hook(hooks_[k]);
}

void GradientBuckets::BeginStep() {
  std::fill(fired_.begin(), fired_.end(), 0);
  for (auto& b : buckets_) {
    b.ready = 0;
    b.pending.reset();
  }
  next_launch_ = 0;
  active_ = true;
}

void GradientBuckets::OnGrad(size_t k, const torch::Tensor& g) {
  if (!active_ || fired_[k]) return;
  Bucket& b = buckets_[slots_[k].bucket];
  b.flat.narrow(0, slots_[k].offset, g.numel()).view(g.sizes()).copy_(g);
  fired_[k] = 1;
  if (++b.ready == b.params.size()) LaunchReady();
}

void GradientBuckets::LaunchReady() {
  while (next_launch_ < buckets_.size() && buckets_[next_launch_].ready == buckets_[next_launch_].params.size()) {
    buckets_[next_launch_].pending = dist_.AllReduceSumAsync(buckets_[next_launch_].flat);
    ++next_launch_;
  }
}

void GradientBuckets::Finish() {
  // Parameters that got no gradient this step (the same ones on every rank) count as zero.
  for (size_t i = next_launch_; i < buckets_.size(); ++i) {
    Bucket& b = buckets_[i];
    for (size_t k : b.params)
      if (!fired_[k]) b.flat.narrow(0, slots_[k].offset, params_[k].numel()).zero_();
    b.ready = b.params.size();
  }
  LaunchReady();
  for (auto& b : buckets_) dist_.Wait(b.pending, "all-reducing the gradients");
  active_ = false;
  torch::NoGradGuard no_grad;
  for (size_t k = 0; k < params_.size(); ++k) {
    if (!fired_[k]) continue;
    const torch::Tensor sum = buckets_[slots_[k].bucket].flat.narrow(0, slots_[k].offset, params_[k].numel());
    params_[k].mutable_grad().copy_(sum.view(params_[k].sizes()));
  }
}

// ---- Synchronised BatchNorm

namespace {

thread_local DistContext* tl_sync_bn = nullptr;

struct SyncBnFunction : public torch::autograd::Function<SyncBnFunction> {
  static torch::Tensor forward(torch::autograd::AutogradContext* ctx, torch::Tensor x, torch::Tensor weight,
                               torch::Tensor bias, torch::Tensor running_mean, torch::Tensor running_var,
                               double momentum, double eps) {
    DistContext* d = tl_sync_bn;
    const int64_t C = x.size(1);
    const int64_t n_local = x.numel() / C;
    const auto dopt = x.options().dtype(torch::kDouble);
    // Per-channel sums in double, over every rank's batch.
    torch::Tensor stats = torch::cat({x.sum({0, 2, 3}, false, torch::kDouble), (x * x).sum({0, 2, 3}, false, torch::kDouble),
                                      torch::full({1}, double(n_local), dopt)});
    d->AllReduceSum(stats, "all-reducing BatchNorm statistics");
    const double count = stats[2 * C].item<double>();  // values per channel over every rank
    const torch::Tensor mean = stats.slice(0, 0, C) / count;
    const torch::Tensor var = (stats.slice(0, C, 2 * C) / count - mean * mean).clamp_min(0.0);
    const torch::Tensor invstd = (var + eps).rsqrt().to(x.scalar_type());
    {
      torch::NoGradGuard ng;
      if (running_mean.defined()) {
        running_mean.mul_(1 - momentum).add_(mean.to(running_mean.scalar_type()) * momentum);
        running_var.mul_(1 - momentum).add_((var * (count / std::max(1.0, count - 1))).to(running_var.scalar_type()) * momentum);
      }
    }
    const torch::Tensor xhat = (x - mean.to(x.scalar_type()).view({1, C, 1, 1})) * invstd.view({1, C, 1, 1});
    ctx->save_for_backward({xhat, weight, invstd});
    ctx->saved_data["count"] = count;
    ctx->saved_data["dist"] = int64_t(reinterpret_cast<intptr_t>(d));
    return xhat * weight.view({1, C, 1, 1}) + bias.view({1, C, 1, 1});
  }

  static torch::autograd::variable_list backward(torch::autograd::AutogradContext* ctx,
                                                 torch::autograd::variable_list grads) {
    const auto saved = ctx->get_saved_variables();
    const torch::Tensor& xhat = saved[0];
    const torch::Tensor& weight = saved[1];
    const torch::Tensor& invstd = saved[2];
    auto* d = reinterpret_cast<DistContext*>(intptr_t(ctx->saved_data["dist"].toInt()));
    const double count = ctx->saved_data["count"].toDouble();
    const torch::Tensor g = grads[0].contiguous();
    const int64_t C = g.size(1);
    const torch::Tensor local = torch::cat({g.sum({0, 2, 3}, false, torch::kDouble), (g * xhat).sum({0, 2, 3}, false, torch::kDouble)});
    torch::Tensor global = local.clone();
    d->AllReduceSum(global, "all-reducing BatchNorm gradients");
    const torch::Tensor mean_g = (global.slice(0, 0, C) / count).to(g.scalar_type()).view({1, C, 1, 1});
    const torch::Tensor mean_gx = (global.slice(0, C, 2 * C) / count).to(g.scalar_type()).view({1, C, 1, 1});
    const torch::Tensor dx = (g - mean_g - xhat * mean_gx) * (weight * invstd).view({1, C, 1, 1});
    // The parameters' gradients are this rank's share; GradientBuckets sums them over the ranks.
    const torch::Tensor dw = local.slice(0, C, 2 * C).to(weight.scalar_type());
    const torch::Tensor db = local.slice(0, 0, C).to(weight.scalar_type());
    return {dx, dw, db, torch::Tensor(), torch::Tensor(), torch::Tensor(), torch::Tensor()};
  }
};

}  // namespace

SyncBatchNormScope::SyncBatchNormScope(DistContext* dist) : previous_(tl_sync_bn) { tl_sync_bn = dist; }
SyncBatchNormScope::~SyncBatchNormScope() { tl_sync_bn = previous_; }

torch::Tensor ApplyBatchNorm(torch::nn::BatchNorm2dImpl& bn, const torch::Tensor& x) {
  if (tl_sync_bn == nullptr || !bn.is_training()) return bn.forward(x);
  double momentum = bn.options.momentum().value_or(0.0);
  if (bn.options.track_running_stats() && bn.num_batches_tracked.defined()) {
    torch::NoGradGuard ng;
    bn.num_batches_tracked.add_(1);
    if (!bn.options.momentum().has_value()) momentum = 1.0 / double(bn.num_batches_tracked.item<int64_t>());
  }
  const int64_t C = x.size(1);
  const torch::Tensor w = bn.options.affine() ? bn.weight : torch::ones({C}, x.options());
  const torch::Tensor b = bn.options.affine() ? bn.bias : torch::zeros({C}, x.options());
  return SyncBnFunction::apply(x, w, b, bn.options.track_running_stats() ? bn.running_mean : torch::Tensor(),
                               bn.options.track_running_stats() ? bn.running_var : torch::Tensor(), momentum,
                               bn.options.eps());
}

}  // namespace geosem::net
