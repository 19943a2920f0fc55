// What the CAN frames do to the SIL's numbers, in one place: the measurement -> frame mapping the
// bus harness sends, the codec's rounding applied in-process (--quantize can), and the reading
// of ControllerStatus back into the harness's ControlOut. Both --bus and --quantize can go
// through these functions, so the two modes quantize identically by construction.
#pragma once

#include <memory>

#include "protocol/messages.hpp"
#include "sim/controllers.hpp"

namespace lmpc::sim {

// The three input frames' messages for one step (docs/can.md): RTK-fixed position, dual-antenna
// heading with a 1 mrad accuracy, odometry.
struct CanInputs {
  protocol::GnssPosition position;
  protocol::GnssHeading heading;
  protocol::Odometry odometry;
};
CanInputs toCanInputs(const GnssMeasurement& gnss, const Odometry& odo);

// decode(encode(msg)): exactly what a receiver of the frame sees. Throws std::runtime_error
// naming the frame when the codec refuses the value (out of range, non-finite).
protocol::GnssPosition roundTrip(const protocol::GnssPosition& m);
protocol::GnssHeading roundTrip(const protocol::GnssHeading& m);
protocol::Odometry roundTrip(const protocol::Odometry& m);
protocol::SteeringCommand roundTrip(const protocol::SteeringCommand& m);
protocol::SpeedCommand roundTrip(const protocol::SpeedCommand& m);
protocol::ControllerStatus roundTrip(const protocol::ControllerStatus& m);

// The measurement as the ECU decodes it.
void quantizeInputs(GnssMeasurement& gnss, Odometry& odo);

// The ControllerStatus the firmware loop reports for a controller output: the verdict of the
// loop's report, the fields encoded by the firmware's own output stage (app::encodeOutputs).
protocol::ControllerStatus statusFor(const ControlOut& c);
// The diagnostics of ControlOut as the harness reads them from a ControllerStatus frame.
void applyStatus(const protocol::ControllerStatus& s, ControlOut& c);

// --quantize can: wraps an in-process controller so that it sees the CAN-rounded measurement,
// starts like the firmware loop (first decoded pose, measured speed and steering as u(k-1)),
// and its command and diagnostics leave through the codec's rounding.
std::unique_ptr<SimController> makeCanQuantized(std::unique_ptr<SimController> inner);

}  // namespace lmpc::sim
