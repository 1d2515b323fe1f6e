// Data-parallel training across processes and machines (LibTorch-free header; docs/net.md,
// "Training on several processes or machines").
//
// geosem uses torch.distributed's c10d engine as LibTorch ships it: a TCPStore (tcp://HOST:PORT,
// hosted by rank 0) or a FileStore (file:///shared/path) for the rendezvous, and
// ProcessGroupGloo for the collectives (CPU tensors; NCCL in CUDA builds compiled with it). What
// a rank does is in train.h; this header only says how ranks find each other.
#pragma once

#include <functional>
#include <string>

namespace geosem::net {

struct DistOptions {
  int world_size = 1;       // processes taking part (1 = not distributed)
  int rank = 0;             // this process, 0..world_size-1; rank 0 writes every file
  std::string init;         // tcp://HOST:PORT or file:///path (the rendezvous); empty with world_size 1
  std::string backend = "auto";  // gloo | nccl | auto (nccl for --device cuda when built with it, else gloo)
  double timeout_s = 120;   // a collective or the rendezvous waiting longer than this fails, naming the
                            // rank that went quiet (each rank's heartbeat in the store tells which)
  bool active() const { return world_size > 1; }
  void Check() const;       // throws geosem::Error naming the bad flag
};

// Fills what the flags did not give from the launcher's environment: torchrun-style WORLD_SIZE,
// RANK, MASTER_ADDR, MASTER_PORT (tcp://MASTER_ADDR:MASTER_PORT; port 29500 if unset), or
// Slurm's SLURM_NTASKS / SLURM_PROCID (with MASTER_ADDR set by the batch script). Flags win over
// the environment. `getenv` is injectable for tests (nullptr: the process environment).
// `given_world`, `given_rank`, `given_init`: which flags the command line gave.
DistOptions ResolveDistOptions(DistOptions flags, bool given_world, bool given_rank, bool given_init,
                               const std::function<const char*(const char*)>& getenv = nullptr);

// Whether this build has the distributed engine (Gloo headers and c10d at compile time).
bool HaveDistributed();
// Whether this build can use NCCL (a CUDA LibTorch built with c10d NCCL, and GEOSEM_NCCL).
bool HaveNccl();

}  // namespace geosem::net
