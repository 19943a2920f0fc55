// Glue between a CanBus, the loop and its RouteReceiver (route_receiver.hpp): route frames go
// to the receiver, every other frame to the loop; between two steps an accepted route is
// adopted; after a step the RouteStatus frame goes out through the loop's transmit gate.
#pragma once

#include <cstddef>
#include <cstdint>

#include "app/bus_io.hpp"
#include "app/route_receiver.hpp"

namespace lmpc::app {

// drainBus() with the route frames to routes (stamped now_us, the loop's clock). A transfer
// brings bursts of route frames: max_frames bounds the frames read per call.
template <class Loop, class Routes>
std::size_t drainBus(hal::CanBus& bus, Loop& loop, Routes& routes, std::uint64_t now_us, std::size_t max_frames) {
  std::size_t n = 0;
  hal::CanFrame f;
  while (n < max_frames && bus.receive(f) == hal::kOk) {
    if (!routes.onFrame(f, now_us)) loop.onFrame(f);
    ++n;
  }
  reportBusState(bus, loop);
  return n;
}

// Between two steps: the receiver's timeout, then an accepted route handed to the loop. Returns
// true when the loop took a new route (its next step follows it). A route of a GNSS frame epoch
// the engaged loop cannot pair yet (no fix of that epoch so far: ControlLoop::canAdoptFrame)
// stays pending in the receiver until one arrives; a newer transfer replaces it.
template <class Loop, class Routes>
bool adoptPendingRoute(Loop& loop, Routes& routes, std::uint64_t now_us) {
  routes.poll(now_us);
  if (!routes.pending() || !loop.canAdoptFrame(routes.pendingFrameEpoch())) return false;
  typename Routes::Handover h;
  if (!routes.takePending(h)) return false;
  return loop.adoptRoute(*h.path, h.route_id, h.window_start_m, h.more_follows, h.frame_epoch);
}

// After a step: RouteStatus, admitted by the transmit gate like the loop's own frames.
template <class Loop, class Routes>
bool sendRouteStatus(hal::CanBus& bus, Loop& loop, Routes& routes) {
  const hal::CanFrame f = routes.statusFrame(loop.routeProgress_m(), loop.windowAhead_m());
  if (f.len == 0 || !loop.admitForSend(f)) return false;
  if (bus.send(f) != hal::kOk) {
    loop.countTxFailure();
    return false;
  }
  loop.onSent(f);
  return true;
}

}  // namespace lmpc::app
