// CPU allocator policy: large tensors are recycled inside the process instead of being mapped and
// unmapped at every operation.
#pragma once

#include <cstddef>

namespace vecset {

// glibc serves blocks over its mmap threshold (at most 32 MB by default) with fresh mappings and
// returns them to the kernel when freed, so every large intermediate (a decoder chunk's attention
// scores are about 200 MB) is page-faulted in again, 4 KB at a time where transparent huge pages
// are off (Debian's default, `madvise`). Raising the mmap and trim thresholds to `bytes` keeps
// freed blocks for reuse. Measured on a 2-core machine, `vecset --threads 1 roundtrip` of the demo
// object at 64^3 with vecset-tiny: 22.0 s and 1.54 M page faults before, 7.2 s and 0.22 M after.
// Leaves the allocator alone when the user tunes it (GLIBC_TUNABLES naming malloc, or
// MALLOC_MMAP_THRESHOLD_ / MALLOC_TRIM_THRESHOLD_ set). Returns whether the policy is in force.
bool keep_freed_memory_for_reuse(std::size_t bytes = std::size_t(1) << 30);

// Gives the freed memory the allocator keeps back to the system (glibc: malloc_trim), so that a
// long-lived process's resident size is what it uses. Cheap between jobs, not inside them.
void trim_freed_memory();

}  // namespace vecset
