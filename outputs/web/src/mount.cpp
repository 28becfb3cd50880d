#include "vibfuse/web/mount.hpp"

#include <unistd.h>

namespace vibfuse::web {

Handoff::~Handoff() {
  if (fd >= 0) ::close(fd);
}

Mount::~Mount() {
  // Requests nobody took: their sockets close with them.
  Handoff* h = nullptr;
  while (ring_.pop(h)) delete h;
}

bool Mount::matches(std::string_view path) const {
  for (const auto& p : prefixes_) {
    if (path.size() >= p.size() && path.compare(0, p.size(), p) == 0 &&
        (path.size() == p.size() || path[p.size()] == '/')) {
      return true;
    }
  }
  return false;
}

bool Mount::offer(std::unique_ptr<Handoff>& h) {
  if (!open()) return false;
  if (!ring_.push(h.get())) return false;
  (void)h.release();  // the ring owns it now
  return true;
}

std::unique_ptr<Handoff> Mount::take() {
  Handoff* h = nullptr;
  if (!ring_.pop(h)) return nullptr;
  return std::unique_ptr<Handoff>(h);
}

}  // namespace vibfuse::web
