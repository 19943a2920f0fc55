// FIFO of CAN frames over caller-sized inline storage (ETL style: the size-erased FrameRing
// is what APIs take, FrameRingStorage<N> owns the slots). Full rings refuse, never overwrite.
#pragma once

#include <cstddef>

#include "hal/can_frame.hpp"

namespace lmpc::hal {

class FrameRing {
 public:
  FrameRing(const FrameRing&) = delete;
  FrameRing& operator=(const FrameRing&) = delete;

  bool push(const CanFrame& frame) {
    if (count_ == capacity_) return false;
    slots_[(head_ + count_) % capacity_] = frame;
    ++count_;
    return true;
  }

  bool pop(CanFrame& frame) {
    if (count_ == 0) return false;
    frame = slots_[head_];
    head_ = (head_ + 1) % capacity_;
    --count_;
    return true;
  }

  std::size_t size() const { return count_; }
  std::size_t capacity() const { return capacity_; }
  bool empty() const { return count_ == 0; }

 protected:
  FrameRing(CanFrame* slots, std::size_t capacity) : slots_(slots), capacity_(capacity) {}
  ~FrameRing() = default;

 private:
  CanFrame* slots_;
  std::size_t capacity_;
  std::size_t head_ = 0;
  std::size_t count_ = 0;
};

template <std::size_t N>
class FrameRingStorage final : public FrameRing {
  static_assert(N > 0, "a ring needs at least one slot");

 public:
  FrameRingStorage() : FrameRing(storage_, N) {}

 private:
  CanFrame storage_[N];
};

}  // namespace lmpc::hal
