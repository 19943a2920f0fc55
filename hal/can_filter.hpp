// Fixed-size list of the 11-bit ids a bus endpoint accepts. Storage is inline, no heap.
#pragma once

#include <cstddef>
#include <cstdint>

#include "hal/status.hpp"

namespace lmpc::hal {

class CanIdFilter {
 public:
  static constexpr std::size_t kCapacity = 16;
  static constexpr std::uint32_t kMaxStandardId = 0x7FF;

  // A new filter accepts every id (SocketCAN's default) until assign() is called.
  constexpr CanIdFilter() = default;

  // Accept exactly these ids; count == 0 accepts nothing. -EINVAL: too many or not 11-bit.
  Status assign(const std::uint32_t* ids, std::size_t count) {
    if (count > kCapacity || (count > 0 && ids == nullptr)) return -EINVAL;
    for (std::size_t i = 0; i < count; ++i) {
      if (ids[i] > kMaxStandardId) return -EINVAL;
    }
    for (std::size_t i = 0; i < count; ++i) ids_[i] = ids[i];
    count_ = count;
    accept_all_ = false;
    return kOk;
  }

  void acceptAll() {
    count_ = 0;
    accept_all_ = true;
  }

  bool accepts(std::uint32_t id) const {
    if (accept_all_) return true;
    for (std::size_t i = 0; i < count_; ++i) {
      if (ids_[i] == id) return true;
    }
    return false;
  }

  bool acceptsAll() const { return accept_all_; }
  std::size_t size() const { return count_; }
  std::uint32_t operator[](std::size_t i) const { return ids_[i]; }

 private:
  std::uint32_t ids_[kCapacity] = {};
  std::size_t count_ = 0;
  bool accept_all_ = true;
};

}  // namespace lmpc::hal
