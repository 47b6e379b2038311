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

#include <optional>
#include <string_view>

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

}  // namespace cinepilot::runtime
