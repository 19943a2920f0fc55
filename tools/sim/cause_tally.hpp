// Safe stops counted by cause (lmpc_longrun): one slot per app::SafeStopCause, sized by its
// Count entry, and one line that names every cause with its count.
#pragma once

#include <cstddef>
#include <cstdio>

#include "app/control_loop.hpp"

namespace lmpc::sim {

struct CauseTally {
  int count[app::kSafeStopCauses] = {};

  // A cause outside the enum (a corrupted value) is not counted in another cause's slot.
  bool add(app::SafeStopCause c) {
    const int i = static_cast<int>(c);
    if (i < 0 || i >= app::kSafeStopCauses) return false;
    ++count[i];
    return true;
  }
  int of(app::SafeStopCause c) const { return count[static_cast<int>(c)]; }

  // "name n, name n, ..." over every cause but None; returns what snprintf returns.
  int format(char* out, std::size_t size) const {
    int used = 0;
    if (size > 0) out[0] = '\0';
    for (int i = 1; i < app::kSafeStopCauses; ++i) {
      const std::size_t at = used < 0 || static_cast<std::size_t>(used) >= size ? size : static_cast<std::size_t>(used);
      const int n = std::snprintf(out + at, size - at, "%s%s %d", i > 1 ? ", " : "",
                                  app::toString(static_cast<app::SafeStopCause>(i)), count[i]);
      if (n < 0) return n;
      used += n;
    }
    return used;
  }
};

}  // namespace lmpc::sim
