// CPU allocator policy: large tensors are recycled inside the process instead of being mapped and
// unmapped at every operation.
#pragma once

#include <cstddef>
#include <string>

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

// The glibc malloc tunables the vecset program runs under: the same 1 GB mmap and trim thresholds,
// and transparent huge pages for the heap and for mapped blocks (glibc.malloc.hugetlb=1, glibc
// 2.35+; older versions ignore it). mallopt() from main() cannot reach every block: a block that
// a worker thread allocates comes from that thread's arena, and one larger than an arena's 64 MB
// heap is mapped and unmapped every time whatever the thresholds, and nothing but a tunable turns
// huge pages on for the heap. Measured on the 2-core machine (`vecset bench runtime --skip-dit
// --skip-vae-encoder --vae-dtype bf16 --vae-queries 300000`, the released decoder): 1.8-1.9 M page
// faults under mallopt() alone, 12-29 k under these tunables; the same speed where faults are
// cheap, and 10,500-11,400 against 13,900-15,500 queries/s where the virtual machine made them
// slow (docs/conventions.md, "Memory").
std::string allocator_tunables();

// Runs this program again (execv of /proc/self/exe, the same arguments, PID and environment) with
// allocator_tunables() added to GLIBC_TUNABLES, since glibc reads them only at start-up. Returns
// without restarting where that cannot help or was not wanted: not glibc, a sanitizer's allocator,
// the tunables already in force, GLIBC_TUNABLES naming malloc or MALLOC_*_ set by the user,
// VECSET_ALLOCATOR=system, or an execv that fails. Call it first thing in main(), before threads
// or files exist.
void restart_with_allocator_tunables(char** argv);

// Whether this build can run under allocator_tunables() at all (glibc on Linux, no sanitizer's
// allocator).
bool allocator_tunables_can_apply();

// The allocator policy in force in this process, for reports: "glibc tunables (...)", "freed
// blocks kept (mallopt)" or "system".
std::string allocator_policy_in_force();

// Gives the freed memory the allocator keeps back to the system (glibc: malloc_trim), so that a
// long-lived process's resident size is what it uses. Cheap between jobs, not inside them.
void trim_freed_memory();

}  // namespace vecset
