#pragma once

/// @file
/// How a process that handles a stream of volumes keeps its memory.

#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace octcal {

/// Keeps freed memory in the process instead of handing it back to the kernel. Every volume
/// allocates the same buffers again (tens of kB to tens of MB: contour tops, voted pixels, cells,
/// pixel lists), and glibc maps each allocation over 128 KiB afresh and trims its heap once
/// 128 KiB are free, so each volume's buffers are new pages: ~12 µs per 4 KiB page fault on a
/// virtual machine, 3–6 ms of a 30–45 ms full-size detection. Here allocations below 32 MiB (glibc's
/// largest mmap threshold) come from the heap and freed memory stays mapped up to 1 GiB, so the
/// buffers of one volume are reused by the next. Call at the start of main, before any thread.
inline void KeepFreedMemoryMapped() {
#if defined(__GLIBC__)
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
#endif
}

}  // namespace octcal
