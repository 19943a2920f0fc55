// readRouteFile: a route file read line by line into the RouteParser, so that a file of any
// size needs only one line buffer.
#include <cerrno>
#include <cstdio>

#include "app/route_file.hpp"

namespace lmpc::app {

namespace {
constexpr std::size_t kLineBuffer = 512;
// A full buffer without a line end is always refused by the parser, never split.
static_assert(kLineBuffer > static_cast<std::size_t>(kRouteLineMax) + 1, "line buffer shorter than a line");
}  // namespace

RouteFileResult readRouteFile(const char* path, RoutePointsView out) {
  RouteFileResult r;
  r.status = RouteFileStatus::CannotOpen;
  std::FILE* f = path != nullptr ? std::fopen(path, "rb") : nullptr;
  if (f == nullptr) {
    r.os_error = path != nullptr ? errno : EINVAL;
    return r;
  }
  RouteParser parser(out);
  char line[kLineBuffer];
  std::size_t n = 0;
  bool more = true;
  int read_error = 0;
  while (more) {
    const int c = getc_unlocked(f);  // our own FILE, one thread
    if (c == EOF) {
      if (std::ferror(f) != 0) read_error = errno != 0 ? errno : EIO;
      break;
    }
    if (c != '\n') {
      line[n++] = static_cast<char>(c);
      if (n < sizeof line) continue;
    }
    more = parser.feedLine(line, n);
    n = 0;
  }
  if (more && n > 0 && read_error == 0) parser.feedLine(line, n);  // the last line has no '\n'
  std::fclose(f);
  if (read_error != 0) {
    r.os_error = read_error;
    return r;
  }
  return parser.finish();
}

}  // namespace lmpc::app
