#include "m7/can_selftest.hpp"

#include <initializer_list>

#include "hal/manual_clock.hpp"
#include "m7/mmio_can_bus.hpp"

namespace lmpc::m7 {

namespace {

class Checker {
 public:
  explicit Checker(Console& out) : out_(out) {}
  void expect(bool ok, const char* what) {
    if (ok) return;
    ++failures_;
    out_.print("# can selftest FAILED: ");
    out_.print(what);
    out_.print("\n");
  }
  int failures() const { return failures_; }

 private:
  Console& out_;
  int failures_ = 0;
};

void clearRegs(BxCanRegs& r) {
  r.tsr = 0;
  r.rf0r = 0;
  r.esr = 0;
  for (BxCanMailbox* m : {&r.tx[0], &r.tx[1], &r.tx[2], &r.rx[0], &r.rx[1]}) {
    m->ir = 0;
    m->dtr = 0;
    m->dlr = 0;
    m->dhr = 0;
  }
}

// What the controller would do on reception: one frame in FIFO 0.
void arrive(BxCanRegs& r, std::uint32_t id, std::uint8_t len, std::uint32_t lo, std::uint32_t hi) {
  r.rx[0].ir = id << bxcan::kIrStidShift;
  r.rx[0].dtr = len;
  r.rx[0].dlr = lo;
  r.rx[0].dhr = hi;
  r.rf0r = 1;
}

}  // namespace

int runCanSelfTest(Console& out, IrqMask& irq) {
  Checker c(out);
  BxCanRegs regs{};
  clearRegs(regs);
  hal::ManualClock clock(1000);
  hal::FrameRingStorage<2> ring;
  MmioCanBus bus(regs, ring, clock, irq);

  // Transmit: mailbox 0 free.
  regs.tsr = bxcan::kTsrTme0;
  hal::CanFrame tx;
  tx.id = 0x123;
  tx.len = 6;
  for (int i = 0; i < 8; ++i) tx.data[i] = static_cast<std::uint8_t>(0x10 + i);
  c.expect(bus.send(tx) == hal::kOk, "send into a free mailbox");
  c.expect(regs.tx[0].ir == (0x123u << 21 | bxcan::kIrTxrq), "TIR: id and TXRQ");
  c.expect(regs.tx[0].dtr == 6, "TDTR: DLC");
  c.expect(regs.tx[0].dlr == 0x13121110u && regs.tx[0].dhr == 0x17161514u, "TDLR/TDHR: Intel byte order");
  regs.tsr = 0;  // all three mailboxes pending
  c.expect(bus.send(tx) == -ENOBUFS, "send with every mailbox busy");
  c.expect(bus.counters().tx_ok == 1 && bus.counters().tx_dropped == 1, "tx counters");

  // Receive through the interrupt hook.
  arrive(regs, 0x2A0, 8, 0x44332211u, 0x88776655u);
  clock.set_us(5000);
  bus.onRxInterrupt();
  c.expect((regs.rf0r & bxcan::kRfrRfom) != 0, "FIFO slot released");
  hal::CanFrame rx;
  c.expect(bus.receive(rx) == hal::kOk, "receive after interrupt");
  c.expect(rx.id == 0x2A0 && rx.len == 8 && rx.data[0] == 0x11 && rx.data[7] == 0x88, "received frame");
  c.expect(rx.stamp_us == 5000, "received frame stamped at interrupt time");
  c.expect(bus.receive(rx) == -EAGAIN, "empty ring");
  c.expect(bus.waitReadable(0) == -ETIMEDOUT, "poll on empty ring");

  // Filter, remote frames, full ring, controller overrun, bus-off.
  const std::uint32_t ids[] = {0x100};
  c.expect(bus.setFilters(ids, 1) == hal::kOk, "set filter");
  arrive(regs, 0x2A0, 1, 0, 0);
  bus.onRxInterrupt();
  c.expect(ring.empty(), "filtered id not queued");
  arrive(regs, 0x100, 1, 0, 0);
  regs.rx[0].ir = regs.rx[0].ir | bxcan::kIrRtr;
  bus.onRxInterrupt();
  c.expect(ring.empty(), "remote frame not queued");
  for (int i = 0; i < 3; ++i) {
    arrive(regs, 0x100, 1, static_cast<std::uint32_t>(i), 0);
    bus.onRxInterrupt();
  }
  c.expect(ring.size() == 2 && bus.counters().rx_overflow == 1, "full ring counts an overflow");
  arrive(regs, 0x100, 1, 0, 0);
  regs.rf0r = bxcan::kRfrFovr;  // overrun, nothing pending
  bus.onRxInterrupt();
  c.expect(bus.counters().rx_overflow == 2, "controller overrun counted");
  c.expect(bus.waitReadable(0) == hal::kOk, "poll with frames queued");
  regs.esr = bxcan::kEsrBoff;
  bus.onErrorInterrupt();
  bus.onErrorInterrupt();
  c.expect(bus.counters().bus_off == 1 && bus.counters().in_bus_off, "bus-off counted once");
  regs.esr = 0;
  bus.onErrorInterrupt();
  c.expect(!bus.counters().in_bus_off, "bus-off cleared on recovery");

  out.print(c.failures() == 0 ? "# can selftest ok\n" : "# can selftest failed\n");
  return c.failures();
}

}  // namespace lmpc::m7
