#pragma once
/// @file
/// Thin wrappers over libsystemd's `sd_notify(3)` / `sd_watchdog_enabled(3)` for running
/// cinepilot as a `Type=notify` service with a watchdog (config/cinepilot.service,
/// docs/deploy.md).
///
/// Every function is safe to call when not started by systemd (no `NOTIFY_SOCKET`): it does
/// nothing and returns false. When cinepilot was built without libsystemd (pkg-config module
/// `libsystemd` not found at configure time) every function is a no-op returning false, and
/// `systemdSupportCompiled()` says so.
///
/// Typical use, in the runtime's supervisor loop:
/// @code
///   notifyReady();                                   // after configuration and thread start
///   const auto period = watchdogInterval();          // WatchdogSec, if enabled
///   while (running) {
///     if (period && all_stages_alive && now - last_ping >= *period / 2) notifyWatchdog();
///     notifyStatus("t=12.3 s plans=61");             // shown by `systemctl status`
///   }
///   notifyStopping();
/// @endcode
///
/// Thread safety: all functions may be called from any thread (sd_notify opens a datagram
/// socket per call and keeps no state). No function throws.

#include <atomic>
#include <cstddef>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace cinepilot::runtime {

/// True when this build links libsystemd (otherwise every notify call is a no-op).
bool systemdSupportCompiled();

/// True when the process was started by systemd with a notification socket
/// (`NOTIFY_SOCKET` is set), i.e. when the notify calls below can have an effect.
bool runningUnderSystemd();

/// Tells systemd the service finished starting up (`READY=1`). Call once, after the
/// configuration was validated and the pipeline threads run; `Type=notify` units count as
/// "activating" until then and fail after `TimeoutStartSec`.
/// @return true if the message was sent.
bool notifyReady();

/// Pets the watchdog (`WATCHDOG=1`). Call at least every `*watchdogInterval() / 2` while the
/// pipeline is healthy; if systemd sees no ping for `WatchdogSec` it kills the service
/// (SIGABRT) and, with `Restart=on-failure`, restarts it.
/// @return true if the message was sent.
bool notifyWatchdog();

/// Sets the one-line status shown by `systemctl status cinepilot` (`STATUS=...`). Newlines in
/// `text` are replaced by spaces (a newline would start a new notify assignment).
/// @return true if the message was sent.
bool notifyStatus(std::string_view text);

/// Tells systemd the service is shutting down (`STOPPING=1`).
/// @return true if the message was sent.
bool notifyStopping();

/// The watchdog timeout configured for this process (`WatchdogSec=` of the unit) [s], or
/// empty when the watchdog is disabled, not running under systemd, or built without
/// libsystemd. Ping at half this interval or faster.
std::optional<double> watchdogInterval();

/// Liveness of the pipeline stages, so that the watchdog is only petted while every stage
/// makes progress (a deadlocked planner must trigger a restart even if the main thread runs).
///
/// Each stage calls `beat(i, now)` from its own thread after each cycle; the supervisor asks
/// `firstStale`. Use one monotonic *wall* time base for both (e.g. a `WallClock`), never
/// simulated time: the watchdog is about the process being stuck in real time.
/// Thread safety: `beat` is lock-free and may run concurrently with everything else; the
/// stage list is fixed at construction. Not copyable.
class StageHeartbeats {
 public:
  /// @param stage_names one name per stage (for logs); may be empty (then nothing is stale).
  explicit StageHeartbeats(std::vector<std::string> stage_names);
  StageHeartbeats(const StageHeartbeats&) = delete;
  StageHeartbeats& operator=(const StageHeartbeats&) = delete;

  /// Records progress of stage `stage` at `now_s` [s]. Out-of-range indices and non-finite
  /// times are ignored.
  void beat(std::size_t stage, double now_s);

  /// The first stage that never beat or whose last beat is older than `max_age_s` at
  /// `now_s`, or empty when all stages are alive.
  std::optional<std::size_t> firstStale(double now_s, double max_age_s) const;

  /// Time of the last beat of `stage` [s], or empty if it never beat (or is out of range).
  std::optional<double> lastBeat(std::size_t stage) const;

  std::size_t size() const { return names_.size(); }
  /// Name of `stage`; "?" when out of range.
  const std::string& name(std::size_t stage) const;

 private:
  std::vector<std::string> names_;
  std::unique_ptr<std::atomic<double>[]> last_beat_s_;  // NaN = never
};

/// Decides when to send `WATCHDOG=1`: every `period_s` (half the watchdog interval), and only
/// while `StageHeartbeats::firstStale(now, max_stage_age_s)` is empty. Call `poll` from the
/// supervisor loop at least a few times per period. Single-threaded (the supervisor's).
class WatchdogPinger {
 public:
  enum class Poll {
    kDisabled,   ///< no watchdog configured: nothing to do
    kNotDue,     ///< pinged less than period_s ago
    kPinged,     ///< all stages alive: WATCHDOG=1 sent (or the send function called)
    kWithheld,   ///< a stage is stale: no ping, so systemd will restart us if it stays stuck
  };

  /// @param heartbeats stage liveness; must outlive the pinger.
  /// @param watchdog_interval_s `watchdogInterval()` (empty = disabled). Pings every half.
  /// @param max_stage_age_s a stage whose last beat is older than this is considered stuck.
  /// @param send what to call to ping (default `notifyWatchdog`; tests inject their own).
  WatchdogPinger(const StageHeartbeats& heartbeats, std::optional<double> watchdog_interval_s,
                 double max_stage_age_s, std::function<bool()> send = notifyWatchdog);

  /// One supervisor tick at wall time `now_s` [s].
  Poll poll(double now_s);

  /// The stage that caused the last kWithheld (empty otherwise), for one log line.
  std::optional<std::size_t> lastStaleStage() const { return last_stale_; }
  /// [s] ping period, or empty when disabled.
  std::optional<double> period_s() const { return period_s_; }

 private:
  const StageHeartbeats& heartbeats_;
  std::optional<double> period_s_;
  double max_stage_age_s_;
  std::function<bool()> send_;
  std::optional<double> last_ping_s_;
  std::optional<std::size_t> last_stale_;
};

}  // namespace cinepilot::runtime
