// Host-side checks of the SocketCAN backend that need no CAN interface. The vcan0 behaviour
// is tested in tests/hal/vcan/ (label vcan).
#include "hal/socketcan/socketcan_bus.hpp"

#include <gtest/gtest.h>

#include <cerrno>
#include <cstring>

namespace lmpc::hal {
namespace {

TEST(SocketCanBus, OpenFailsWithAStatusWhenTheKernelOrInterfaceIsMissing) {
  SocketCanBus bus;
  // An interface name no machine has: on a kernel without CAN the socket step fails first.
  const Status s = bus.open("lmpcnone0");
  EXPECT_FALSE(bus.isOpen());
  if (s == -EAFNOSUPPORT) {
    EXPECT_STREQ("socket", bus.failedStep());
  } else {
    EXPECT_EQ(-ENODEV, s) << std::strerror(-s);
    EXPECT_STREQ("interface", bus.failedStep());
  }
}

TEST(SocketCanBus, ClosedBusAnswersEveryCallWithEbadf) {
  SocketCanBus bus;
  (void)bus.open("lmpcnone0");
  CanFrame f;
  f.id = 0x10;
  EXPECT_EQ(-EBADF, bus.send(f));
  EXPECT_EQ(-EBADF, bus.receive(f));
  EXPECT_EQ(-EBADF, bus.waitReadable(1000));
  EXPECT_EQ(0u, bus.counters().tx_ok);
  EXPECT_EQ(0u, bus.counters().tx_dropped);
}

TEST(SocketCanBus, RejectsBadInterfaceNamesBeforeTouchingTheKernel) {
  SocketCanBus bus;
  EXPECT_EQ(-EINVAL, bus.open(""));
  EXPECT_EQ(-EINVAL, bus.open(nullptr));
  EXPECT_EQ(-ENAMETOOLONG, bus.open("a_name_longer_than_ifnamsiz"));
  EXPECT_STREQ("interface", bus.failedStep());
}

TEST(SocketCanBus, FiltersSetBeforeOpenAreKept) {
  SocketCanBus bus;
  const std::uint32_t ids[] = {0x100, 0x200};
  EXPECT_EQ(kOk, bus.setFilters(ids, 2));
  EXPECT_EQ(2u, bus.filters().size());
}

}  // namespace
}  // namespace lmpc::hal
