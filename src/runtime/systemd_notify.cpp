#include "cinepilot/runtime/systemd_notify.hpp"

#include <cstdint>
#include <cstdlib>
#include <string>

#if CINEPILOT_HAVE_SYSTEMD
#include <systemd/sd-daemon.h>
#endif

namespace cinepilot::runtime {

#if CINEPILOT_HAVE_SYSTEMD

namespace {
bool send(const std::string& message) {
  // unset_environment = 0: threads started later still see NOTIFY_SOCKET.
  return sd_notify(0, message.c_str()) > 0;
}
}  // namespace

bool systemdSupportCompiled() { return true; }

bool runningUnderSystemd() {
  const char* socket = std::getenv("NOTIFY_SOCKET");
  return socket != nullptr && socket[0] != '\0';
}

bool notifyReady() { return send("READY=1"); }
bool notifyWatchdog() { return send("WATCHDOG=1"); }
bool notifyStopping() { return send("STOPPING=1"); }

bool notifyStatus(std::string_view text) {
  std::string message = "STATUS=";
  message.reserve(message.size() + text.size());
  for (const char c : text) {
    message.push_back(c == '\n' || c == '\r' ? ' ' : c);
  }
  return send(message);
}

std::optional<double> watchdogInterval() {
  std::uint64_t usec = 0;
  if (sd_watchdog_enabled(0, &usec) > 0 && usec > 0) {
    return static_cast<double>(usec) * 1e-6;
  }
  return std::nullopt;
}

#else  // built without libsystemd: documented no-ops

bool systemdSupportCompiled() { return false; }
bool runningUnderSystemd() {
  const char* socket = std::getenv("NOTIFY_SOCKET");
  return socket != nullptr && socket[0] != '\0';
}
bool notifyReady() { return false; }
bool notifyWatchdog() { return false; }
bool notifyStatus(std::string_view) { return false; }
bool notifyStopping() { return false; }
std::optional<double> watchdogInterval() { return std::nullopt; }

#endif

}  // namespace cinepilot::runtime
