// Process-wide settings of the C runtime's allocator, for the cadapt command line.
#pragma once

// Make glibc's malloc give large freed buffers back to the system: a fixed trim threshold
// (16 MB), which also keeps the mmap threshold at its 128 KB default instead of letting it
// grow with every large buffer freed (up to 32 MB), so large buffers are mapped and unmapped
// rather than kept in each thread's arena. Adaptation frees large transient buffers (a
// refinement pass's cavity, the edge lists of a measurement) on pool threads, and what one
// arena kept was not reused by another: the peak resident size grew by what every arena
// held. Returns whether the setting was taken.
bool release_freed_memory_eagerly();
