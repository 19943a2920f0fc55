// The few newlib hooks a bare-metal image may pull in. There is no heap: _sbrk always fails,
// so any malloc would return null; tools/memcheck proves malloc is not linked at all.
#include <sys/stat.h>

#include <cerrno>
#include <cstddef>

#include "m7/semihosting.hpp"

extern "C" {

void* _sbrk(std::ptrdiff_t /*increment*/) {
  errno = ENOMEM;
  return reinterpret_cast<void*>(-1);
}

[[noreturn]] void _exit(int status) { lmpc::m7::semihosting::exit(status == 0); }

int _write(int fd, const char* buf, int len) {
  if (fd != 1 && fd != 2) {
    errno = EBADF;
    return -1;
  }
  char chunk[65];
  int done = 0;
  while (done < len) {
    int n = 0;
    while (n < 64 && done + n < len) {
      chunk[n] = buf[done + n];
      ++n;
    }
    chunk[n] = '\0';
    lmpc::m7::semihosting::write0(chunk);
    done += n;
  }
  return len;
}

int _read(int /*fd*/, char* /*buf*/, int /*len*/) {
  errno = ENOSYS;
  return -1;
}
int _close(int /*fd*/) { return -1; }
int _fstat(int /*fd*/, struct stat* st) {
  st->st_mode = S_IFCHR;
  return 0;
}
int _isatty(int /*fd*/) { return 1; }
int _lseek(int /*fd*/, int /*offset*/, int /*whence*/) { return 0; }
int _kill(int /*pid*/, int /*sig*/) {
  errno = EINVAL;
  return -1;
}
int _getpid() { return 1; }

// A pure virtual call or a failed assert ends the run instead of reaching libstdc++'s
// terminate or newlib's fiprintf (which would pull in stdio and malloc).
[[noreturn]] void __cxa_pure_virtual() {
  lmpc::m7::semihosting::write0("# fault: pure virtual call\n");
  lmpc::m7::semihosting::exit(false);
}

[[noreturn]] void __assert_func(const char* file, int /*line*/, const char* /*func*/, const char* expr) {
  lmpc::m7::semihosting::write0("# assert failed: ");
  lmpc::m7::semihosting::write0(expr);
  lmpc::m7::semihosting::write0(" in ");
  lmpc::m7::semihosting::write0(file);
  lmpc::m7::semihosting::write0("\n");
  lmpc::m7::semihosting::exit(false);
}

}  // extern "C"
