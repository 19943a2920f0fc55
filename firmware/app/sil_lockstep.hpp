// The lockstep rule (docs/app.md, "Lockstep"): a SIL harness is the time master. The input
// frames received since the previous SilTick are the period's; the tick carries the step's
// simulated time t, at which the harness sampled them: they are stamped t - 1 us (received in the
// period the step closes, an age under kMinPropagationAge_s: used as they are) and handed to the
// loop, the bus state is reported, and then the step runs at t. Loss, delay, reordering or a
// total outage of input frames cannot stall or shift a step.
//
// One rule for every place that steps the loop this way: lmpc-ecu --lockstep (ecu_main.cpp) and
// the in-process SIL behind the loopback bus (tools/sim/bus_link.cpp). No heap: the period's
// frames wait in a fixed array; a frame beyond it is dropped and counted.
#pragma once

#include <cstddef>
#include <cstdint>

#include "app/bus_io.hpp"
#include "hal/can_bus.hpp"
#include "hal/can_frame.hpp"
#include "protocol/messages.hpp"

namespace lmpc::app {

template <std::size_t MaxPending = 64>
class SilLockstep {
 public:
  enum class Event {
    Held,     // an input frame, kept for the period's tick
    Dropped,  // an input frame beyond MaxPending (the harness misbehaves): counted, not used
    Tick,     // a valid SilTick: the held frames went to the loop; step the loop at tick_us()
    BadTick,  // a SilTick that fails its checks: that period's step is lost, counted
  };

  // One received frame (route frames are not a period's input: the caller keeps them apart).
  // On Tick the period's frames have been delivered to loop and bus's state reported to it.
  template <class Loop>
  Event onFrame(const hal::CanFrame& f, Loop& loop, const hal::CanBus& bus) {
    if (f.id != protocol::kSilTick.id) {
      if (pending_count_ >= MaxPending) {
        if (dropped_ != UINT32_MAX) ++dropped_;
        return Event::Dropped;
      }
      pending_[pending_count_++] = f;
      return Event::Held;
    }
    const protocol::DecodeResult<protocol::SilTick> t = protocol::decode<protocol::SilTick>(f, tick_rx_);
    if (t.status != protocol::Status::Ok) {
      if (bad_ticks_ != UINT32_MAX) ++bad_ticks_;
      return Event::BadTick;
    }
    tick_us_ = std::uint64_t{t.value.sim_time_ms} * 1000u;
    const std::uint64_t stamp_us = tick_us_ >= 1 ? tick_us_ - 1 : 0;
    for (std::size_t i = 0; i < pending_count_; ++i) {
      pending_[i].stamp_us = stamp_us;  // simulated time: timeouts count simulated periods
      loop.onFrame(pending_[i]);
    }
    pending_count_ = 0;
    reportBusState(bus, loop);  // error frames were counted by the receives before the tick
    return Event::Tick;
  }

  // The simulated time of the last valid tick (us), 0 before the first.
  std::uint64_t tick_us() const { return tick_us_; }
  std::uint32_t badTicks() const { return bad_ticks_; }
  std::uint32_t framesDropped() const { return dropped_; }

 private:
  hal::CanFrame pending_[MaxPending] = {};
  std::size_t pending_count_ = 0;
  std::uint32_t dropped_ = 0;
  std::uint32_t bad_ticks_ = 0;
  protocol::E2eReceiver tick_rx_;
  std::uint64_t tick_us_ = 0;
};

}  // namespace lmpc::app
