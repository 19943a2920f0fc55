// SocketCanBus against a real SocketCAN vcan0. Run through tools/vcan-run (CTest label vcan):
// directly on hosts with vcan, otherwise in the VM. Needs root for tc and raw error frames.
//
// The raw socket below is the test's own independent view of the kernel ABI (error-frame
// injection); the library keeps <linux/can.h> inside its adapter.
#include <linux/can.h>
#include <linux/can/error.h>
#include <net/if.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "hal/linux/linux_clock.hpp"
#include "hal/socketcan/socketcan_bus.hpp"

namespace lmpc::hal {
namespace {

constexpr const char* kIf = "vcan0";
constexpr std::uint32_t kWait_us = 1000000;

CanFrame makeFrame(std::uint32_t id, std::uint8_t tag) {
  CanFrame f;
  f.id = id;
  f.len = 8;
  for (std::uint8_t i = 0; i < 8; ++i) f.data[i] = static_cast<std::uint8_t>(tag + i);
  return f;
}

// Reads until nothing arrives for quiet_us; returns the frames in arrival order.
std::vector<CanFrame> drain(CanBus& bus, std::uint32_t quiet_us = 200000) {
  std::vector<CanFrame> got;
  while (bus.waitReadable(quiet_us) == kOk) {
    CanFrame f;
    while (bus.receive(f) == kOk) got.push_back(f);
  }
  return got;
}

int sh(const std::string& cmd) {
  const std::string full = "PATH=\"$PATH:/usr/sbin:/sbin\" " + cmd;
  return std::system(full.c_str());
}

class Vcan : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_EQ(kOk, a_.open(kIf)) << a_.failedStep() << ": " << std::strerror(errno);
  }
  SocketCanBus a_;
};

TEST_F(Vcan, TwoSocketsExchangeFramesThroughFilters) {
  // Given B listening to two ids only
  SocketCanBus b;
  const std::uint32_t ids[] = {0x120, 0x7FF};
  ASSERT_EQ(kOk, b.setFilters(ids, 2));
  ASSERT_EQ(kOk, b.open(kIf));
  // When A sends listed and unlisted ids
  for (std::uint32_t id : {0x100u, 0x120u, 0x121u, 0x7FFu, 0x000u}) {
    ASSERT_EQ(kOk, a_.send(makeFrame(id, static_cast<std::uint8_t>(id))));
  }
  // Then B gets exactly the listed ones, in order, with payload intact
  const auto got = drain(b);
  ASSERT_EQ(2u, got.size());
  EXPECT_EQ(0x120u, got[0].id);
  EXPECT_EQ(0x7FFu, got[1].id);
  EXPECT_EQ(8, got[0].len);
  EXPECT_EQ(0x20 + 7, got[0].data[7]);
  EXPECT_EQ(5u, a_.counters().tx_ok);
  EXPECT_EQ(2u, b.counters().rx_ok);
  // And the other way round, A (no filter) hears B but not its own frames
  ASSERT_EQ(kOk, b.send(makeFrame(0x300, 1)));
  const auto back = drain(a_);
  ASSERT_EQ(1u, back.size());
  EXPECT_EQ(0x300u, back[0].id);
}

TEST_F(Vcan, FiltersChangedWhileOpenApplyAtOnce) {
  SocketCanBus b;
  ASSERT_EQ(kOk, b.open(kIf));
  const std::uint32_t ids[] = {0x55};
  ASSERT_EQ(kOk, b.setFilters(ids, 1));
  ASSERT_EQ(kOk, a_.send(makeFrame(0x54, 0)));
  ASSERT_EQ(kOk, a_.send(makeFrame(0x55, 0)));
  const auto got = drain(b);
  ASSERT_EQ(1u, got.size());
  EXPECT_EQ(0x55u, got[0].id);
}

TEST_F(Vcan, RxTimestampsAreNonzeroMonotonicAndOnTheLinuxClock) {
  SocketCanBus b;
  ASSERT_EQ(kOk, b.open(kIf));
  LinuxClock clock;
  const std::uint64_t before_us = clock.now_us();
  for (std::uint8_t i = 0; i < 20; ++i) {
    ASSERT_EQ(kOk, a_.send(makeFrame(0x10, i)));
    clock.sleepUntil_us(clock.now_us() + 500);
  }
  const auto got = drain(b);
  const std::uint64_t after_us = clock.now_us();
  ASSERT_EQ(20u, got.size());
  for (std::size_t i = 0; i < got.size(); ++i) {
    EXPECT_NE(0u, got[i].stamp_us);
    if (i > 0) {
      EXPECT_GE(got[i].stamp_us, got[i - 1].stamp_us) << "frame " << i;
    }
    // Same epoch as LinuxClock, within the test's window (loose: TCG guests run late).
    EXPECT_GE(got[i].stamp_us + 5000, before_us);
    EXPECT_LE(got[i].stamp_us, after_us);
  }
  EXPECT_GT(got.back().stamp_us, got.front().stamp_us);  // 20 x 0.5 ms apart, not one instant
}

// Writes a raw frame as another node (or the controller's error path) would.
void writeRaw(const can_frame& cf) {
  const int fd = socket(PF_CAN, SOCK_RAW, CAN_RAW);
  ASSERT_GE(fd, 0);
  ifreq ifr{};
  std::strncpy(ifr.ifr_name, kIf, IFNAMSIZ - 1);
  ASSERT_EQ(0, ioctl(fd, SIOCGIFINDEX, &ifr));
  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = ifr.ifr_ifindex;
  ASSERT_EQ(0, bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr));
  ASSERT_EQ(static_cast<ssize_t>(sizeof cf), write(fd, &cf, sizeof cf));
  close(fd);
}

TEST_F(Vcan, ErrorFrameWithBusOffIsReportedAndRestartClearsIt) {
  // Given a bus filtered to one id (error frames pass CAN_RAW_ERR_FILTER regardless)
  const std::uint32_t ids[] = {0x10};
  ASSERT_EQ(kOk, a_.setFilters(ids, 1));
  // When a bus-off error frame, then a data frame, appear on the bus
  can_frame err{};
  err.can_id = CAN_ERR_FLAG | CAN_ERR_BUSOFF;
  err.can_dlc = CAN_ERR_DLC;
  writeRaw(err);
  can_frame data{};
  data.can_id = 0x10;
  data.can_dlc = 1;
  data.data[0] = 0xAB;
  writeRaw(data);
  // Then receive() skips the error frame, counts it, flags bus-off and returns the data frame
  const auto got = drain(a_);
  ASSERT_EQ(1u, got.size());
  EXPECT_EQ(0x10u, got[0].id);
  EXPECT_EQ(0xAB, got[0].data[0]);
  EXPECT_EQ(1u, a_.counters().error_frames);
  EXPECT_EQ(1u, a_.counters().bus_off);
  EXPECT_TRUE(a_.counters().in_bus_off);
  // And a restarted-controller error frame clears the state but keeps the count
  can_frame restarted{};
  restarted.can_id = CAN_ERR_FLAG | CAN_ERR_RESTARTED;
  restarted.can_dlc = CAN_ERR_DLC;
  writeRaw(restarted);
  EXPECT_TRUE(drain(a_).empty());
  EXPECT_EQ(2u, a_.counters().error_frames);
  EXPECT_EQ(1u, a_.counters().bus_off);
  EXPECT_FALSE(a_.counters().in_bus_off);
}

TEST_F(Vcan, FullQdiscGivesEnobufsThatIsCountedAsDropped) {
  if (geteuid() != 0) GTEST_SKIP() << "tc needs root";
  // Given vcan0 limited to 10 kbit/s by a token bucket with a 1 kB burst
  ASSERT_EQ(0, sh("tc qdisc add dev vcan0 root tbf rate 10kbit burst 1kb latency 1ms"));
  SocketCanConfig cfg;
  cfg.tx_retries = 2;
  cfg.tx_retry_budget_us = 300;
  SocketCanBus limited;
  const Status opened = limited.open(kIf, cfg);
  // When far more frames are sent than the bucket holds
  int enobufs = 0;
  int other = 0;
  constexpr int kFrames = 200;
  for (int i = 0; opened == kOk && i < kFrames; ++i) {
    const Status s = limited.send(makeFrame(0x20, static_cast<std::uint8_t>(i)));
    if (s == -ENOBUFS) {
      ++enobufs;
    } else if (s != kOk) {
      ++other;
    }
  }
  const CanCounters c = limited.counters();
  limited.close();
  EXPECT_EQ(0, sh("tc qdisc del dev vcan0 root"));  // before any assertion can stop us
  ASSERT_EQ(kOk, opened);
  // Then the sends that gave up are the dropped ones, the rest went out
  EXPECT_EQ(0, other);
  EXPECT_GT(enobufs, 0);
  EXPECT_EQ(static_cast<std::uint32_t>(enobufs), c.tx_dropped);
  EXPECT_EQ(static_cast<std::uint32_t>(kFrames), c.tx_ok + c.tx_dropped);
  EXPECT_GT(c.tx_ok, 0u);
}

TEST_F(Vcan, SmallReceiveBufferOverflowIsCounted) {
  // Given a receiver whose socket buffer holds only a few frames
  SocketCanConfig cfg;
  cfg.rcvbuf_bytes = 1;  // the kernel rounds up to its minimum
  SocketCanBus slow;
  ASSERT_EQ(kOk, slow.open(kIf, cfg));
  // When 100 frames arrive before it reads
  constexpr std::uint32_t kFrames = 100;
  for (std::uint32_t i = 0; i < kFrames; ++i) {
    ASSERT_EQ(kOk, a_.send(makeFrame(0x30, static_cast<std::uint8_t>(i))));
  }
  const auto got = drain(slow);
  // Then what it lost is counted, and nothing is unaccounted for
  EXPECT_LT(got.size(), kFrames);
  EXPECT_GT(slow.counters().rx_overflow, 0u);
  EXPECT_EQ(kFrames, slow.counters().rx_ok + slow.counters().rx_overflow);
}

TEST_F(Vcan, FrameFromCanUtilsCansendIsReceived) {
  if (sh("command -v cansend >/dev/null") != 0) GTEST_SKIP() << "can-utils not installed";
  ASSERT_EQ(0, sh("cansend vcan0 123#DEADBEEF"));
  const auto got = drain(a_);
  ASSERT_EQ(1u, got.size());
  EXPECT_EQ(0x123u, got[0].id);
  EXPECT_EQ(4, got[0].len);
  EXPECT_EQ(0xDE, got[0].data[0]);
  EXPECT_EQ(0xEF, got[0].data[3]);
}

}  // namespace
}  // namespace lmpc::hal
