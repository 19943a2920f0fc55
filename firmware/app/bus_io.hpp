// Glue between the loop and a CanBus (any backend): drain the receive queue into the loop,
// send a step's frames. Kept apart so the loop itself stays free of any bus.
#pragma once

#include <cstddef>
#include <cstdint>

#include "app/output_stage.hpp"
#include "hal/can_bus.hpp"

namespace lmpc::app {

// Ids the loop consumes.
inline constexpr std::uint32_t kInputIds[] = {protocol::kGnssPosition.id, protocol::kGnssHeading.id,
                                              protocol::kOdometry.id, protocol::kVehicleRequest.id};

// The ECU's receive range for CanBus::setFilters: 0x100-0x1FF, the block of ids addressed to it
// (docs/can.md). Foreign traffic outside it is dropped by the bus driver; an id inside it that
// the loop does not know reaches the input stage and is counted as unknown_id.
inline constexpr hal::CanIdBlock kInputBlock[] = {{0x100, 0x700}};
constexpr bool inBlock(std::uint32_t id, const hal::CanIdBlock& b) { return (id & b.mask) == (b.base & b.mask); }
static_assert(inBlock(protocol::kGnssPosition.id, kInputBlock[0]) && inBlock(protocol::kGnssHeading.id, kInputBlock[0]) &&
                  inBlock(protocol::kOdometry.id, kInputBlock[0]) && inBlock(protocol::kVehicleRequest.id, kInputBlock[0]),
              "every input id lies in the receive block");
static_assert(!inBlock(protocol::kSteeringCommand.id, kInputBlock[0]) && !inBlock(protocol::kSpeedCommand.id, kInputBlock[0]) &&
                  !inBlock(protocol::kControllerStatus.id, kInputBlock[0]) && !inBlock(protocol::kHeartbeat.id, kInputBlock[0]) &&
                  !inBlock(protocol::kControllerDiag.id, kInputBlock[0]),
              "the ECU's own frames lie outside its receive block");

// Bus state after receiving: bus-off events and the HAL's counters go to the loop.
template <class Loop>
void reportBusState(const hal::CanBus& bus, Loop& loop) {
  loop.onBusState(bus.counters());
}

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
  reportBusState(bus, loop);
  return n;
}

// Sends every frame of out that the loop's transmit gate admits (loop.admitForSend, the last
// check before the bus: a refused frame is never sent); a failed send is counted through
// loop.countTxFailure(), a sent frame reported through loop.onSent(). Returns the number sent.
template <class Loop>
int sendOutputs(hal::CanBus& bus, const StepOutput& out, Loop& loop) {
  int sent = 0;
  for (int i = 0; i < out.frame_count; ++i) {
    const hal::CanFrame& f = out.frames[i];
    if (!loop.admitForSend(f)) continue;
    if (bus.send(f) == hal::kOk) {
      loop.onSent(f);
      ++sent;
    } else {
      loop.countTxFailure();
    }
  }
  return sent;
}

}  // namespace lmpc::app
