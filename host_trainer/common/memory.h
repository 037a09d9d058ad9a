// Process-wide allocator settings for the LibTorch tools (rbd-train, rbd-eval,
// rbd-export).
//
// A training step allocates and frees tensors of tens to hundreds of MB.
// glibc serves blocks above its mmap threshold with mmap and returns them
// with munmap on free, so every step faults in and zeroes every page of every
// large activation again. On the reference machine that cost more than half
// of a training step (docs/performance.md, "Training throughput"). Serving
// all blocks from the heap and never trimming it removes the cost: the
// resident size stays at the peak one step needs, and nothing else changes.
//
// The settings are glibc tunables (glibc.malloc.mmap_max=0,
// glibc.malloc.trim_threshold=2147483647). They must hold from the first
// allocation of the process: set with mallopt() from main(), after LibTorch's
// static initialisation, they were measured to give a fraction of the gain.
// So the tool re-executes itself once with GLIBC_TUNABLES extended.
#pragma once

namespace rbd::host {

// Call first in main(). If the tunables are not in effect yet, extends
// GLIBC_TUNABLES and re-executes /proc/self/exe with the same arguments (does
// not return); if they are, or on a C library without tunables, or when the
// re-execution fails, returns and the program runs with the default allocator
// (only slower). Set RBD_DEFAULT_MALLOC=1 to keep glibc's defaults.
void retain_freed_memory(char** argv);

}  // namespace rbd::host
