#include "cinepilot/core/log.hpp"

#include <array>

namespace cinepilot::log {

bool setLevel(std::string_view name) {
  static constexpr std::array<std::pair<std::string_view, spdlog::level::level_enum>, 7> kLevels{
      {{"trace", spdlog::level::trace},
       {"debug", spdlog::level::debug},
       {"info", spdlog::level::info},
       {"warn", spdlog::level::warn},
       {"warning", spdlog::level::warn},
       {"error", spdlog::level::err},
       {"off", spdlog::level::off}}};
  for (const auto& [n, level] : kLevels) {
    if (n == name) {
      spdlog::set_level(level);
      return true;
    }
  }
  return false;
}

}  // namespace cinepilot::log
