// Fixed-size list of the 11-bit ids a bus endpoint accepts: exact ids, or id blocks given as a
// base and a mask (SocketCAN's can_filter semantics: accept when (id & mask) == (base & mask)).
// Storage is inline, no heap.
#pragma once

#include <cstddef>
#include <cstdint>

#include "hal/status.hpp"

namespace lmpc::hal {

struct CanIdBlock {
  std::uint32_t base = 0;
  std::uint32_t mask = 0x7FF;  // 0x7FF: exactly base
};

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
    for (std::size_t i = 0; i < count; ++i) {
      ids_[i] = ids[i];
      masks_[i] = kMaxStandardId;
    }
    count_ = count;
    accept_all_ = false;
    return kOk;
  }

  // Accept these blocks; count == 0 accepts nothing. -EINVAL: too many, base or mask not 11-bit.
  Status assign(const CanIdBlock* blocks, std::size_t count) {
    if (count > kCapacity || (count > 0 && blocks == nullptr)) return -EINVAL;
    for (std::size_t i = 0; i < count; ++i) {
      if (blocks[i].base > kMaxStandardId || blocks[i].mask > kMaxStandardId) return -EINVAL;
    }
    for (std::size_t i = 0; i < count; ++i) {
      ids_[i] = blocks[i].base & blocks[i].mask;
      masks_[i] = blocks[i].mask;
    }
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
      if ((id & masks_[i]) == ids_[i]) return true;
    }
    return false;
  }

  bool acceptsAll() const { return accept_all_; }
  std::size_t size() const { return count_; }
  std::uint32_t operator[](std::size_t i) const { return ids_[i]; }  // base of entry i
  std::uint32_t mask(std::size_t i) const { return masks_[i]; }

 private:
  std::uint32_t ids_[kCapacity] = {};    // base & mask
  std::uint32_t masks_[kCapacity] = {};
  std::size_t count_ = 0;
  bool accept_all_ = true;
};

}  // namespace lmpc::hal
