// The SocketCAN adapter: the one translation unit that sees <linux/can.h>.
#include "hal/socketcan/socketcan_bus.hpp"

#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <linux/net_tstamp.h>
#include <linux/sock_diag.h>
#include <net/if.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace lmpc::hal {

namespace {

// <linux/errqueue.h>'s scm_timestamping: [0] software, [1] deprecated, [2] hardware.
struct ScmTimestamping {
  timespec ts[3];
};

std::uint64_t toMicros(const timespec& ts) {
  return static_cast<std::uint64_t>(ts.tv_sec) * 1000000u +
         static_cast<std::uint64_t>(ts.tv_nsec) / 1000u;
}

std::uint64_t nowMicros(clockid_t clock) {
  timespec ts{};
  clock_gettime(clock, &ts);
  return toMicros(ts);
}

// Socket stamps are CLOCK_REALTIME; CanFrame::stamp_us is CLOCK_MONOTONIC (LinuxClock's).
std::uint64_t realtimeToMonotonic(std::uint64_t realtime_us) {
  const std::uint64_t mono_us = nowMicros(CLOCK_MONOTONIC);
  const std::uint64_t real_us = nowMicros(CLOCK_REALTIME);
  const std::uint64_t age_us = real_us > realtime_us ? real_us - realtime_us : 0;
  return mono_us > age_us ? mono_us - age_us : 0;
}

void sleepMicros(std::uint64_t us) {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(us / 1000000u);
  ts.tv_nsec = static_cast<long>((us % 1000000u) * 1000u);
  nanosleep(&ts, nullptr);
}

constexpr int kMaxErrorFramesPerReceive = 32;  // keeps receive() bounded under an error storm

}  // namespace

SocketCanBus::~SocketCanBus() { close(); }

void SocketCanBus::close() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

Status SocketCanBus::fail(const char* step, int err) {
  failed_step_ = step;
  close();
  return -(err != 0 ? err : EIO);
}

Status SocketCanBus::open(const char* ifname, const SocketCanConfig& config) {
  close();
  config_ = config;
  failed_step_ = "";
  if (ifname == nullptr || ifname[0] == '\0') return fail("interface", EINVAL);
  if (strnlen(ifname, IFNAMSIZ) >= IFNAMSIZ) return fail("interface", ENAMETOOLONG);

  fd_ = ::socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
  if (fd_ < 0) return fail("socket", errno);

  ifreq ifr{};
  std::memcpy(ifr.ifr_name, ifname, strnlen(ifname, IFNAMSIZ));
  if (ioctl(fd_, SIOCGIFINDEX, &ifr) < 0) return fail("interface", errno);

  const can_err_mask_t err_mask = CAN_ERR_MASK;
  if (setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &err_mask, sizeof err_mask) < 0) {
    return fail("error filter", errno);
  }
  const int own = config.receive_own ? 1 : 0;
  if (setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_RECV_OWN_MSGS, &own, sizeof own) < 0) {
    return fail("receive own", errno);
  }
  const int one = 1;
  if (setsockopt(fd_, SOL_SOCKET, SO_RXQ_OVFL, &one, sizeof one) < 0) {
    return fail("rx overflow count", errno);
  }
  const int stamping = SOF_TIMESTAMPING_RX_SOFTWARE | SOF_TIMESTAMPING_SOFTWARE;
  if (setsockopt(fd_, SOL_SOCKET, SO_TIMESTAMPING, &stamping, sizeof stamping) < 0 &&
      setsockopt(fd_, SOL_SOCKET, SO_TIMESTAMP, &one, sizeof one) < 0) {
    return fail("timestamping", errno);
  }
  if (config.rcvbuf_bytes > 0 &&
      setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &config.rcvbuf_bytes,
                 sizeof config.rcvbuf_bytes) < 0) {
    return fail("receive buffer", errno);
  }
  const Status filtered = driverApplyFilters(filters());
  if (filtered != kOk) return fail("filter", -filtered);

  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = ifr.ifr_ifindex;
  if (bind(fd_, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) < 0) {
    return fail("bind", errno);
  }
  return kOk;
}

Status SocketCanBus::driverApplyFilters(const CanIdFilter& filter) {
  if (fd_ < 0) return kOk;  // kept by CanBus and applied by open()
  can_filter rules[CanIdFilter::kCapacity] = {};
  std::size_t n = 0;
  if (filter.acceptsAll()) {
    rules[0] = can_filter{0, 0};
    n = 1;
  } else {
    // 11-bit id or id block, data frames only: EFF and RTR bits are part of the compared mask.
    for (; n < filter.size(); ++n) {
      rules[n].can_id = filter[n];
      rules[n].can_mask = (filter.mask(n) & CAN_SFF_MASK) | CAN_EFF_FLAG | CAN_RTR_FLAG;
    }
  }
  const socklen_t len = static_cast<socklen_t>(n * sizeof(can_filter));
  if (setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_FILTER, n > 0 ? rules : nullptr, len) < 0) {
    return -errno;
  }
  return kOk;
}

Status SocketCanBus::driverSend(const CanFrame& frame) {
  if (fd_ < 0) return -EBADF;
  can_frame cf{};
  cf.can_id = frame.id & CAN_SFF_MASK;
  cf.can_dlc = frame.len;
  std::memcpy(cf.data, frame.data, frame.len);

  const std::uint64_t start_us = nowMicros(CLOCK_MONOTONIC);
  const std::uint64_t pause_us = config_.tx_retry_budget_us / (config_.tx_retries + 1u) + 1u;
  for (std::uint32_t attempt = 0;; ++attempt) {
    const ssize_t n = ::send(fd_, &cf, sizeof cf, MSG_DONTWAIT);
    if (n == static_cast<ssize_t>(sizeof cf)) return kOk;
    if (n >= 0) return -EIO;
    const int err = errno;
    // ENOBUFS: qdisc or driver queue full; EAGAIN: socket send buffer full. Both pass.
    if (err != ENOBUFS && err != EAGAIN) return -err;
    const std::uint64_t spent_us = nowMicros(CLOCK_MONOTONIC) - start_us;
    if (attempt >= config_.tx_retries || spent_us + pause_us > config_.tx_retry_budget_us) {
      return -ENOBUFS;
    }
    sleepMicros(pause_us);
  }
}

Status SocketCanBus::sendErrorFrame(bool bus_off) {
  if (fd_ < 0) return -EBADF;
  can_frame cf{};
  cf.can_id = CAN_ERR_FLAG | (bus_off ? CAN_ERR_BUSOFF : CAN_ERR_RESTARTED);
  cf.can_dlc = CAN_ERR_DLC;
  const ssize_t n = ::send(fd_, &cf, sizeof cf, MSG_DONTWAIT);
  if (n == static_cast<ssize_t>(sizeof cf)) return kOk;
  return n >= 0 ? -EIO : -errno;
}

Status SocketCanBus::driverReceive(CanFrame& frame) {
  if (fd_ < 0) return -EBADF;
  for (int skipped = 0; skipped <= kMaxErrorFramesPerReceive; ++skipped) {
    can_frame cf{};
    iovec iov{&cf, sizeof cf};
    alignas(cmsghdr) unsigned char control[CMSG_SPACE(sizeof(ScmTimestamping)) +
                                           CMSG_SPACE(sizeof(timeval)) +
                                           CMSG_SPACE(sizeof(std::uint32_t))];
    msghdr msg{};
    msg.msg_iov = &iov;
    msg.msg_iovlen = 1;
    msg.msg_control = control;
    msg.msg_controllen = sizeof control;

    const ssize_t n = recvmsg(fd_, &msg, MSG_DONTWAIT);
    if (n < 0) {
      const int err = errno;
      if (err != EAGAIN && err != EWOULDBLOCK) return -err;
      refreshOverflow();
      return -EAGAIN;
    }
    if (n != static_cast<ssize_t>(sizeof cf)) continue;  // CAN FD or truncated: not ours

    std::uint64_t realtime_us = 0;
    CanCounters& c = mutableCounters();
    for (cmsghdr* h = CMSG_FIRSTHDR(&msg); h != nullptr; h = CMSG_NXTHDR(&msg, h)) {
      if (h->cmsg_level != SOL_SOCKET) continue;
      if (h->cmsg_type == SO_TIMESTAMPING) {
        ScmTimestamping ts{};
        std::memcpy(&ts, CMSG_DATA(h), sizeof ts);
        realtime_us = toMicros(ts.ts[0]);
      } else if (h->cmsg_type == SO_TIMESTAMP) {
        timeval tv{};
        std::memcpy(&tv, CMSG_DATA(h), sizeof tv);
        realtime_us = static_cast<std::uint64_t>(tv.tv_sec) * 1000000u +
                      static_cast<std::uint64_t>(tv.tv_usec);
      } else if (h->cmsg_type == SO_RXQ_OVFL) {
        std::uint32_t dropped = 0;  // the socket's total so far
        std::memcpy(&dropped, CMSG_DATA(h), sizeof dropped);
        if (dropped > c.rx_overflow) c.rx_overflow = dropped;
      }
    }

    if ((cf.can_id & CAN_ERR_FLAG) != 0) {
      ++c.error_frames;
      if ((cf.can_id & CAN_ERR_BUSOFF) != 0) {
        ++c.bus_off;
        c.in_bus_off = true;
      }
      if ((cf.can_id & CAN_ERR_RESTARTED) != 0) c.in_bus_off = false;
      continue;
    }
    if ((cf.can_id & (CAN_EFF_FLAG | CAN_RTR_FLAG)) != 0 || cf.can_dlc > 8) continue;

    frame.id = cf.can_id & CAN_SFF_MASK;
    frame.len = cf.can_dlc;
    std::memset(frame.data, 0, sizeof frame.data);
    std::memcpy(frame.data, cf.data, cf.can_dlc);
    std::uint64_t stamp_us =
        realtime_us != 0 ? realtimeToMonotonic(realtime_us) : nowMicros(CLOCK_MONOTONIC);
    // Converting clocks per frame jitters by a few us; keep stamps non-decreasing.
    if (stamp_us < last_stamp_us_) stamp_us = last_stamp_us_;
    last_stamp_us_ = stamp_us;
    frame.stamp_us = stamp_us;
    return kOk;
  }
  return -EAGAIN;
}

void SocketCanBus::refreshOverflow() {
  // SO_RXQ_OVFL reports losses only with the next queued frame; when the queue has run dry
  // the same socket drop counter is read directly, so the count is current after a drain.
  std::uint32_t meminfo[SK_MEMINFO_VARS] = {};
  socklen_t len = sizeof meminfo;
  if (getsockopt(fd_, SOL_SOCKET, SO_MEMINFO, meminfo, &len) == 0 &&
      len >= (SK_MEMINFO_DROPS + 1) * sizeof(std::uint32_t)) {
    CanCounters& c = mutableCounters();
    if (meminfo[SK_MEMINFO_DROPS] > c.rx_overflow) c.rx_overflow = meminfo[SK_MEMINFO_DROPS];
  }
}

Status SocketCanBus::driverWaitReadable(std::uint32_t timeout_us) {
  if (fd_ < 0) return -EBADF;
  pollfd p{fd_, POLLIN, 0};
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(timeout_us / 1000000u);
  ts.tv_nsec = static_cast<long>((timeout_us % 1000000u) * 1000u);
  const int rc = ppoll(&p, 1, &ts, nullptr);
  if (rc < 0) return -errno;
  if (rc == 0) return -ETIMEDOUT;
  if ((p.revents & POLLIN) != 0) return kOk;
  return -EIO;
}

}  // namespace lmpc::hal
