// SIL over CAN (tools/sil --bus IFNAME): the harness keeps plant, sensors and drift and talks to
// the firmware only through frames. On a SocketCAN interface the firmware is lmpc-ecu in
// --lockstep, one child process per run; on "loopback" it is the same ControlLoop in this
// process behind a LoopbackPair, stepped by the same lockstep rule (docs/app.md).
#pragma once

#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "sim/controllers.hpp"
#include "sim/paths.hpp"
#include "sim/runner.hpp"

namespace lmpc::sim {

inline constexpr const char* kLoopbackBus = "loopback";

// A run over the bus failed: no reply, the ECU died, a frame was refused. what() says which.
struct BusError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Empty when spec can run over the bus; otherwise why not (the ECU runs the product
// controller with its own weights only).
std::string busUnsupported(const RunSpec& spec);

// The SimController of a --bus run: starts the firmware, sends each step's measurement as
// Odometry, GNSS_Position and GNSS_Heading, returns the decoded commands and status.
bool makeBusController(const RunSpec& spec, const Polyline& path, std::unique_ptr<SimController>& out,
                       std::string& error);

// Where this kernel has no SocketCAN (or no vcan0), re-executes the program with argv through
// tools/vcan-run, sharing rw_dirs writable; returns only when no re-exec is needed. A failure
// is a message in error and false.
bool reexecWhereCanExists(const std::string& ifname, int argc, char** argv, const std::vector<std::string>& rw_dirs,
                          std::string& error);

// Empties FILE (the candump log of a whole invocation; each run appends to it).
bool startCandumpLog(const std::string& file, std::string& error);

}  // namespace lmpc::sim
