#pragma once
/// @file
/// The one logging facade: every module logs through these, so the executable decides the
/// sink and level in one place (spdlog underneath).

#include <string_view>

#include <spdlog/spdlog.h>

namespace cinepilot::log {

template <class... Args>
void debug(spdlog::format_string_t<Args...> fmt, Args&&... args) {
  spdlog::debug(fmt, std::forward<Args>(args)...);
}
template <class... Args>
void info(spdlog::format_string_t<Args...> fmt, Args&&... args) {
  spdlog::info(fmt, std::forward<Args>(args)...);
}
template <class... Args>
void warn(spdlog::format_string_t<Args...> fmt, Args&&... args) {
  spdlog::warn(fmt, std::forward<Args>(args)...);
}
template <class... Args>
void error(spdlog::format_string_t<Args...> fmt, Args&&... args) {
  spdlog::error(fmt, std::forward<Args>(args)...);
}

/// Sets the global level from a name (trace, debug, info, warn, error, off).
/// @return false when the name is not a level.
bool setLevel(std::string_view name);

}  // namespace cinepilot::log
