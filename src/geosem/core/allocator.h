// How geosem's processes keep the memory they free (glibc malloc).
//
// A frame allocates tens of megabytes of short-lived buffers (the network's activations, the
// class probabilities at 640x480, depth maps) and frees them again. glibc's default then gives
// much of that back to the kernel (mmap'd blocks unmapped, the heap top trimmed), and the next
// frame pays a page fault for every 4 KiB it touches again. With two frames in flight (the
// overlapped pipeline) or two networks alternating, that measured 83-104 ms per network call
// instead of 50 ms on the 2-core AMD EPYC of docs/net.md ("Speed"). KeepFreedMemory() makes
// blocks up to 32 MiB come from the heap and never trims it, and gives every thread the one main
// arena (a thread's own arena gives its memory back regardless; allocator.cc): the process keeps
// its peak heap, which it needed anyway, and reuses it.
//
// geosem's command line and benchmarks call it first thing; a library user may call it once at
// start-up (it changes the whole process's allocator; a no-op without glibc).
#pragma once

namespace geosem {

// Returns true when the settings took effect (glibc), false otherwise.
bool KeepFreedMemory();

}  // namespace geosem
