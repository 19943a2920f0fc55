// Glue between the loop and a CanBus (any backend): drain the receive queue into the loop,
// send a step's frames. Kept apart so the loop itself stays free of any bus.
#pragma once

#include <cstddef>
#include <cstdint>

#include "app/output_stage.hpp"
#include "hal/can_bus.hpp"

namespace lmpc::app {

// Ids the loop consumes; for CanBus::setFilters.
inline constexpr std::uint32_t kInputIds[] = {protocol::kGnssPosition.id, protocol::kGnssHeading.id,
                                              protocol::kOdometry.id};

// Receives until the bus is empty or max_frames were read (a babbling node cannot starve the
// step); each frame goes to loop.onFrame(). Returns the number of frames read.
template <class Loop>
std::size_t drainBus(hal::CanBus& bus, Loop& loop, std::size_t max_frames = 64) {
  std::size_t n = 0;
  hal::CanFrame f;
  while (n < max_frames && bus.receive(f) == hal::kOk) {
    loop.onFrame(f);
    ++n;
  }
  return n;
}

// Sends every frame of out; a failed send is counted through loop.countTxFailure().
// Returns the number of frames sent.
template <class Loop>
int sendOutputs(hal::CanBus& bus, const StepOutput& out, Loop& loop) {
  int sent = 0;
  for (int i = 0; i < out.frame_count; ++i) {
    if (bus.send(out.frames[i]) == hal::kOk) ++sent;
    else loop.countTxFailure();
  }
  return sent;
}

}  // namespace lmpc::app
