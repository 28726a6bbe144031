#include "process_memory.h"

#include <malloc.h>

namespace {
// Free memory at the top of a heap beyond this is given back (bytes).
constexpr int kTrimThreshold = 16 << 20;
}  // namespace

bool release_freed_memory_eagerly() {
#ifdef M_TRIM_THRESHOLD
  return mallopt(M_TRIM_THRESHOLD, kTrimThreshold) == 1;
#else
  return false;
#endif
}
