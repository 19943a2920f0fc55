// Frame decoder: arbitrary id/len/data through every frame spec (generic and typed decoders),
// then the receive path of one E2eReceiver per spec over the rest of the input as a frame
// stream, then typed encoders fed with arbitrary doubles.
// Properties: an accepted frame's values lie on the table's [min, max] and re-encode to the
// same raw signals; every receive outcome is counted exactly once; an encoded frame decodes.
#include <cstddef>
#include <cstdint>
#include <iterator>

#include "fuzz_input.hpp"
#include "protocol/codec.hpp"
#include "protocol/frames.hpp"
#include "protocol/messages.hpp"

namespace lmpc::fuzz {
namespace {

using namespace lmpc::protocol;

hal::CanFrame readFrame(FuzzInput& in) {
  hal::CanFrame f;
  const std::uint8_t sel = in.u8();
  // Mostly one of our ids so that CRC and range checks are reached; sometimes any 32-bit id.
  f.id = sel < 224 ? kFrames[sel % std::size(kFrames)]->id : in.u32();
  const std::uint8_t len = in.u8();
  f.len = len < 200 ? 8 : len;
  in.bytes(f.data, 8);
  f.stamp_us = in.u64();
  return f;
}

// Frames with a correct CRC are rare in random data: optionally repair it so that the range and
// sequence checks see authentic frames too.
void maybeFixCrc(FuzzInput& in, hal::CanFrame& f) {
  if ((in.u8() & 1) == 0) return;
  const FrameSpec* spec = findFrame(f.id);
  if (spec != nullptr && f.len == spec->dlc) f.data[0] = e2eCrc(spec->data_id, f.data, f.len);
}

void checkAccepted(const FrameSpec& spec, const hal::CanFrame& f, const SignalValues& v) {
  FUZZ_CHECK(f.id == spec.id && f.len == spec.dlc);
  FUZZ_CHECK(e2eCrc(spec.data_id, f.data, f.len) == f.data[0]);
  for (std::uint8_t i = 0; i < spec.signal_count; ++i) {
    const SignalSpec& s = spec.signals[i];
    // raw * factor + offset may land one rounding step outside [min, max] (65535 * 0.0001).
    const double tol = s.factor * 1e-9;
    FUZZ_CHECK(std::isfinite(v.v[i]) && v.v[i] >= s.min - tol && v.v[i] <= s.max + tol);
  }
  FUZZ_CHECK(v.v[kCounterSignal] <= kCounterMax);
  hal::CanFrame re;
  const Status st = encodeFrame(spec, v, static_cast<std::uint8_t>(v.v[kCounterSignal]), re);
  FUZZ_CHECK(st == Status::Ok);
  for (std::uint8_t i = kCounterSignal; i < spec.signal_count; ++i)
    FUZZ_CHECK(readRaw(spec.signals[i], re.data) == readRaw(spec.signals[i], f.data));
}

template <class Msg>
void typedDecode(const hal::CanFrame& f) {
  const DecodeResult<Msg> r = decode<Msg>(f);
  SignalValues v;
  const Status generic = decodeFrame(FrameOf<Msg>::spec, f, v);
  FUZZ_CHECK(r.status == generic);
  if (r.status != Status::Ok) return;
  // The typed value re-encodes to a frame that decodes to the same value.
  const std::uint8_t counter = static_cast<std::uint8_t>(v.v[kCounterSignal]);
  const EncodeResult e = encode(r.value, counter);
  FUZZ_CHECK(e.status == Status::Ok);
  SignalValues v2;
  FUZZ_CHECK(decodeFrame(FrameOf<Msg>::spec, e.frame, v2) == Status::Ok);
  for (std::uint8_t i = kCounterSignal; i < FrameOf<Msg>::spec.signal_count; ++i) FUZZ_CHECK(v2.v[i] == v.v[i]);
}

void decodeAll(const hal::CanFrame& f) {
  for (const FrameSpec* spec : kFrames) {
    SignalValues v;
    const Status st = decodeFrame(*spec, f, v);
    if (st == Status::Ok) checkAccepted(*spec, f, v);
    if (f.id != spec->id) FUZZ_CHECK(st == Status::UnknownId);
  }
  const FrameSpec* found = findFrame(f.id);
  FUZZ_CHECK(found == nullptr || found->id == f.id);
  typedDecode<GnssPosition>(f);
  typedDecode<GnssHeading>(f);
  typedDecode<Odometry>(f);
  typedDecode<SteeringCommand>(f);
  typedDecode<SpeedCommand>(f);
  typedDecode<ControllerStatus>(f);
  typedDecode<Heartbeat>(f);
}

std::uint32_t total(const E2eReceiver& rx) {
  return rx.valid + rx.unknown_id + rx.wrong_length + rx.bad_crc + rx.counter_repeated + rx.counter_jump +
         rx.out_of_range + rx.timeouts;
}

// Physical value given to an encoder: near the signal's range or any double.
template <class Msg>
void encodeRoundTrip(const Msg& m, std::uint8_t counter) {
  const EncodeResult e = encode(m, counter);
  if (e.status != Status::Ok) {
    FUZZ_CHECK(e.frame.id == 0 && e.frame.len == 0);  // fail closed: nothing half-encoded
    return;
  }
  FUZZ_CHECK(counter <= kCounterMax);
  FUZZ_CHECK(decode<Msg>(e.frame).status == Status::Ok);
}

void encoders(FuzzInput& in) {
  const std::uint8_t c = in.u8() % 17;
  encodeRoundTrip(GnssPosition{in.scaled(0.2), in.scaled(0.2), static_cast<FixQuality>(in.u8() % 8)}, c);
  encodeRoundTrip(GnssHeading{in.scaled(1e-4), in.scaled(1e-4), static_cast<HeadingQuality>(in.u8() % 6)}, c);
  encodeRoundTrip(Odometry{in.scaled(3e-3), in.scaled(1e-4), in.scaled(4e-5)}, c);
  encodeRoundTrip(SteeringCommand{in.scaled(4e-5)}, c);
  encodeRoundTrip(SpeedCommand{in.scaled(3e-3)}, c);
  ControllerStatus s;
  s.verdict = static_cast<Verdict>(in.u8() % 6);
  s.safe_stop_request = in.u8() & 1;
  s.qp_status = static_cast<QpStatusCode>(in.u8() % 8);
  s.fault_flags = in.u8();
  s.drift_reasons = in.u16();
  s.dead_reckoning_s = in.scaled(5e-4);
  s.qp_iterations = in.u16();
  s.step_time_us = in.u32();
  encodeRoundTrip(s, c);
  encodeRoundTrip(Heartbeat{static_cast<EcuState>(in.u8() % 6), in.u32(), in.u8()}, c);
}

}  // namespace
}  // namespace lmpc::fuzz

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace lmpc;
  using namespace lmpc::fuzz;
  using namespace lmpc::protocol;
  FuzzInput in(data, size);
  hal::CanFrame first = readFrame(in);
  decodeAll(first);
  maybeFixCrc(in, first);
  decodeAll(first);

  E2eReceiver rx[std::size(kFrames)];
  std::uint32_t calls[std::size(kFrames)] = {};
  const std::uint8_t max_delta = in.u8();
  for (E2eReceiver& r : rx) r.max_delta_counter = static_cast<std::uint8_t>(1 + max_delta % 14);
  for (int n = 0; n < 64 && in.remaining() >= 12; ++n) {
    hal::CanFrame f = readFrame(in);
    maybeFixCrc(in, f);
    const std::size_t k = in.u8() % std::size(kFrames);
    E2eReceiver& r = rx[k];
    const std::uint64_t last_before = r.last_valid_us;
    if (in.u8() < 16) {
      const bool was_timed_out = r.timed_out;
      const Status t = checkTimeout(r, in.u16(), f.stamp_us);
      FUZZ_CHECK(t == Status::Ok || t == Status::Timeout);
      if (t == Status::Timeout && !was_timed_out) ++calls[k];
      continue;
    }
    SignalValues v;
    const Status st = receive(*kFrames[k], f, r, v);
    ++calls[k];
    if (st == Status::Ok) {
      checkAccepted(*kFrames[k], f, v);
      FUZZ_CHECK(r.last_valid_us == f.stamp_us && r.have_counter);
      FUZZ_CHECK(r.last_counter == static_cast<std::uint8_t>(v.v[kCounterSignal]));
    } else {
      FUZZ_CHECK(r.last_valid_us == last_before);  // a rejected frame never refreshes the timeout
    }
  }
  for (std::size_t k = 0; k < std::size(kFrames); ++k) FUZZ_CHECK(total(rx[k]) == calls[k]);
  encoders(in);
  return 0;
}
