#include "hal/loopback/frame_ring.hpp"

#include <gtest/gtest.h>

namespace lmpc::hal {
namespace {

TEST(FrameRing, WrapsAroundKeepingFifoOrder) {
  FrameRingStorage<3> ring;
  EXPECT_EQ(3u, ring.capacity());
  CanFrame f;
  std::uint32_t next_in = 0;
  std::uint32_t next_out = 0;
  // Interleave pushes and pops so head and tail cross the end of the storage several times.
  for (int round = 0; round < 10; ++round) {
    while (ring.size() < ring.capacity()) {
      f.id = next_in++;
      ASSERT_TRUE(ring.push(f));
    }
    f.id = 999;
    EXPECT_FALSE(ring.push(f));
    for (int k = 0; k < 2; ++k) {
      ASSERT_TRUE(ring.pop(f));
      EXPECT_EQ(next_out++, f.id);
    }
  }
  while (ring.pop(f)) EXPECT_EQ(next_out++, f.id);
  EXPECT_EQ(next_in, next_out);
  EXPECT_TRUE(ring.empty());
}

}  // namespace
}  // namespace lmpc::hal
