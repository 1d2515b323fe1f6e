#!/usr/bin/env python3
"""All-reduce time of one gradient's worth of float32 (default 3.1 M values = 12.5 MB, the
quarter-width network) over torch.distributed's Gloo on this machine, the same c10d code geosem
train links (Debian's python3-torch and libtorch-dev are one build). Median of --reps.

  python3 bench/allreduce.py --world 2 [--values 3100000] [--reps 20] [--port 29650]
Prints one JSON line: world, values, bytes, median_ms, min_ms, algorithmic bandwidth (GB/s).
"""
import argparse, json, os, statistics, sys, time

import torch
import torch.distributed as dist
import torch.multiprocessing as mp


def worker(rank, a, q):
    os.environ["MASTER_ADDR"] = "127.0.0.1"
    os.environ["MASTER_PORT"] = str(a.port)
    torch.set_num_threads(1)
    dist.init_process_group("gloo", rank=rank, world_size=a.world)
    t = torch.ones(a.values)
    times = []
    for i in range(a.reps + 3):
        dist.barrier()
        s = time.perf_counter()
        dist.all_reduce(t)
        e = time.perf_counter() - s
        if i >= 3:
            times.append(e)
    if rank == 0:
        q.put(times)
    dist.destroy_process_group()


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--world", type=int, default=2)
    p.add_argument("--values", type=int, default=3_100_000)
    p.add_argument("--reps", type=int, default=20)
    p.add_argument("--port", type=int, default=29650)
    a = p.parse_args()
    ctx = mp.get_context("spawn")
    q = ctx.SimpleQueue()
    procs = [ctx.Process(target=worker, args=(r, a, q)) for r in range(a.world)]
    for pr in procs:
        pr.start()
    times = q.get()
    for pr in procs:
        pr.join()
    med = statistics.median(times)
    nbytes = a.values * 4
    # Ring all-reduce moves 2 (N-1)/N of the buffer through each rank's link.
    algbw = 2 * (a.world - 1) / a.world * nbytes / med / 1e9
    print(json.dumps({"world": a.world, "values": a.values, "bytes": nbytes, "median_ms": med * 1e3,
                      "min_ms": min(times) * 1e3, "bus_GBps": algbw}))


if __name__ == "__main__":
    sys.exit(main())
