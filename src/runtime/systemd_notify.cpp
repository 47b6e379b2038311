#include "cinepilot/runtime/systemd_notify.hpp"

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <limits>
#include <string>
#include <utility>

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

// ---- stage heartbeats and watchdog gating (independent of libsystemd) ----

StageHeartbeats::StageHeartbeats(std::vector<std::string> stage_names)
    : names_(std::move(stage_names)),
      last_beat_s_(std::make_unique<std::atomic<double>[]>(names_.size())) {
  for (std::size_t i = 0; i < names_.size(); ++i) {
    last_beat_s_[i].store(std::numeric_limits<double>::quiet_NaN(), std::memory_order_relaxed);
  }
}

void StageHeartbeats::beat(std::size_t stage, double now_s) {
  if (stage < names_.size() && std::isfinite(now_s)) {
    last_beat_s_[stage].store(now_s, std::memory_order_release);
  }
}

std::optional<double> StageHeartbeats::lastBeat(std::size_t stage) const {
  if (stage >= names_.size()) return std::nullopt;
  const double t = last_beat_s_[stage].load(std::memory_order_acquire);
  if (std::isnan(t)) return std::nullopt;
  return t;
}

std::optional<std::size_t> StageHeartbeats::firstStale(double now_s, double max_age_s) const {
  for (std::size_t i = 0; i < names_.size(); ++i) {
    const double t = last_beat_s_[i].load(std::memory_order_acquire);
    // NaN (never beat) fails the comparison and counts as stale.
    if (!(now_s - t <= max_age_s)) return i;
  }
  return std::nullopt;
}

const std::string& StageHeartbeats::name(std::size_t stage) const {
  static const std::string kUnknown = "?";
  return stage < names_.size() ? names_[stage] : kUnknown;
}

WatchdogPinger::WatchdogPinger(const StageHeartbeats& heartbeats,
                               std::optional<double> watchdog_interval_s,
                               double max_stage_age_s, std::function<bool()> send)
    : heartbeats_(heartbeats), max_stage_age_s_(max_stage_age_s), send_(std::move(send)) {
  if (watchdog_interval_s && *watchdog_interval_s > 0 && std::isfinite(*watchdog_interval_s)) {
    period_s_ = *watchdog_interval_s / 2;
  }
}

WatchdogPinger::Poll WatchdogPinger::poll(double now_s) {
  if (!period_s_) return Poll::kDisabled;
  if (last_ping_s_ && now_s - *last_ping_s_ < *period_s_) return Poll::kNotDue;
  last_stale_ = heartbeats_.firstStale(now_s, max_stage_age_s_);
  if (last_stale_) return Poll::kWithheld;
  if (send_) send_();
  last_ping_s_ = now_s;
  return Poll::kPinged;
}

}  // namespace cinepilot::runtime
