// Register block of a bxCAN controller (ST RM0385, STM32F7 reference manual, section 40.9):
// only the transmit mailboxes and receive FIFO 0 that MmioCanBus uses. CAN1 sits at 0x40006400.
#pragma once

#include <cstdint>

namespace lmpc::m7 {

struct BxCanMailbox {
  volatile std::uint32_t ir;    // TIxR / RIxR: id (STID 31:21), IDE, RTR, TXRQ
  volatile std::uint32_t dtr;   // TDTxR / RDTxR: DLC 3:0
  volatile std::uint32_t dlr;   // data bytes 0-3
  volatile std::uint32_t dhr;   // data bytes 4-7
};

struct BxCanRegs {
  volatile std::uint32_t mcr;   // 0x000
  volatile std::uint32_t msr;   // 0x004
  volatile std::uint32_t tsr;   // 0x008: TME0..2 at bits 26..28
  volatile std::uint32_t rf0r;  // 0x00C: FMP0 1:0, FOVR0 bit 4, RFOM0 bit 5
  volatile std::uint32_t rf1r;  // 0x010
  volatile std::uint32_t ier;   // 0x014: FMPIE0 bit 1
  volatile std::uint32_t esr;   // 0x018: BOFF bit 2
  volatile std::uint32_t btr;   // 0x01C
  std::uint32_t reserved0[88];  // 0x020..0x17F
  BxCanMailbox tx[3];           // 0x180
  BxCanMailbox rx[2];           // 0x1B0: FIFO 0, FIFO 1
};

static_assert(sizeof(BxCanMailbox) == 16, "mailbox layout");
static_assert(__builtin_offsetof(BxCanRegs, tx) == 0x180, "bxCAN TX mailboxes at 0x180");
static_assert(__builtin_offsetof(BxCanRegs, rx) == 0x1B0, "bxCAN RX FIFOs at 0x1B0");

namespace bxcan {
constexpr std::uint32_t kTsrTme0 = 1u << 26;  // TME1, TME2 follow
constexpr std::uint32_t kRfrFmpMask = 0x3u;
constexpr std::uint32_t kRfrFovr = 1u << 4;
constexpr std::uint32_t kRfrRfom = 1u << 5;
constexpr std::uint32_t kIrTxrq = 1u << 0;
constexpr std::uint32_t kIrRtr = 1u << 1;
constexpr std::uint32_t kIrIde = 1u << 2;
constexpr int kIrStidShift = 21;
constexpr std::uint32_t kEsrBoff = 1u << 2;
constexpr std::uintptr_t kCan1Base = 0x40006400u;
}  // namespace bxcan

}  // namespace lmpc::m7
