// Masks the interrupt that feeds a driver's ring while the thread side touches it.
#pragma once

namespace lmpc::m7 {

class IrqMask {
 public:
  IrqMask(const IrqMask&) = delete;
  IrqMask& operator=(const IrqMask&) = delete;

  // Returns the previous state for restore(), so masks nest.
  unsigned mask() { return driverMask(); }
  void restore(unsigned previous) { driverRestore(previous); }

 protected:
  IrqMask() = default;
  ~IrqMask() = default;

 private:
  virtual unsigned driverMask() = 0;
  virtual void driverRestore(unsigned previous) = 0;
};

// Scoped mask: unmasks on every return path.
class IrqGuard {
 public:
  explicit IrqGuard(IrqMask& m) : m_(m), previous_(m.mask()) {}
  ~IrqGuard() { m_.restore(previous_); }
  IrqGuard(const IrqGuard&) = delete;
  IrqGuard& operator=(const IrqGuard&) = delete;

 private:
  IrqMask& m_;
  unsigned previous_;
};

// For hosted builds and tests, where the "interrupt" is a plain call on the same thread.
class NoIrqMask final : public IrqMask {
 private:
  unsigned driverMask() override { return 0; }
  void driverRestore(unsigned /*previous*/) override {}
};

}  // namespace lmpc::m7
