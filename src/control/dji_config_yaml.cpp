// The field list of DjiConfig and the loader of the `dji:` section of config/cinepilot.yaml.
// Compiled in every build (the config can be checked on a machine without the SDK).
#include <stdexcept>
#include <string>

#include <yaml-cpp/yaml.h>

#include "cinepilot/core/config_fields.hpp"

#include "cinepilot/control/dji_vehicle.hpp"

namespace cinepilot::control {

const config::Fields<DjiConfig>& djiConfigFields() {
  using config::closed;
  using config::leftOpen;
  using D = DjiConfig;
  static const config::Fields<DjiConfig> fields = [] {
    config::Fields<DjiConfig> f;
    f.text(
         "device", [](D & c) -> auto& { return c.device; }, "serial port of the OSDK UART", true)
        .number(
            "baud_rate", [](D & c) -> auto& { return c.baud_rate; }, "baud", closed(4800, 1000000),
            "one of 4800, 9600, 19200, 38400, 57600, 115200, 230400, 921600, 1000000 (as set "
            "in DJI Assistant 2)")
        .number(
            "app_id", [](D & c) -> auto& { return c.app_id; }, "", closed(0, 2147483647),
            "application id from developer.dji.com (0: given elsewhere; required to fly)")
        .text(
            "app_key", [](D & c) -> auto& { return c.app_key; },
            "application key (empty: given elsewhere; required to fly)")
        .number(
            "response_timeout_s", [](D & c) -> auto& { return c.response_timeout_s; }, "s",
            closed(1e-3, 30), "wait for each acknowledgement (rounded up to whole seconds)")
        .number(
            "telemetry_rate_hz", [](D & c) -> auto& { return c.telemetry_rate_hz; }, "Hz",
            closed(1, 1000), "package 0: attitude, velocity, altitude (SDK limit 200 Hz)")
        .number(
            "status_rate_hz", [](D & c) -> auto& { return c.status_rate_hz; }, "Hz",
            closed(1, 1000), "package 1: GPS, gimbal, flight status (SDK limit 50 Hz)")
        .number(
            "slow_rate_hz", [](D & c) -> auto& { return c.slow_rate_hz; }, "Hz", closed(1, 1000),
            "package 2: GPS details, home height (SDK limit 1 Hz)")
        .number(
            "min_gps_signal_level", [](D & c) -> auto& { return c.min_gps_signal_level; }, "",
            closed(0, 5), "GPS gate: signal level 0 (worst) .. 5")
        .number(
            "min_satellites", [](D & c) -> auto& { return c.min_satellites; }, "", closed(0, 64),
            "GPS gate: visible satellites")
        .number(
            "min_gps_fix_type", [](D & c) -> auto& { return c.min_gps_fix_type; }, "", closed(0, 5),
            "GPS gate: fix type (0 disables)")
        .number(
            "gps_hold_s", [](D & c) -> auto& { return c.gps_hold_s; }, "s", closed(0, 600),
            "how long the gate must hold")
        .number(
            "gps_wait_timeout_s", [](D & c) -> auto& { return c.gps_wait_timeout_s; }, "s",
            closed(0, 3600), "start() fails if the gate has not passed by then (>= gps_hold_s)")
        .flag(
            "allow_takeoff", [](D & c) -> auto& { return c.allow_takeoff; },
            "on the ground at start: take off (else start() fails)")
        .number(
            "takeoff_timeout_s", [](D & c) -> auto& { return c.takeoff_timeout_s; }, "s",
            closed(1, 120), "how long the take-off may take")
        .choice(
            "on_stop", [](D & c) -> auto& { return c.on_stop; },
            std::vector<std::pair<std::string, DjiStopAction>>{{"land", DjiStopAction::kLand},
                                                               {"hover", DjiStopAction::kHover}},
            "what stop() does with an airborne vehicle")
        .number(
            "link_timeout_s", [](D & c) -> auto& { return c.link_timeout_s; }, "s", closed(0.05, 5),
            "older telemetry means the link is lost")
        .number(
            "command_ack_timeout_s", [](D & c) -> auto& { return c.command_ack_timeout_s; }, "s",
            closed(0.1, 10), "the FC must show SDK control within this")
        .number(
            "gimbal_tolerance_rad", [](D & c) -> auto& { return c.gimbal_tolerance_rad; }, "rad",
            closed(0.001, 1), "gimbal not following beyond this ...")
        .number(
            "gimbal_ack_timeout_s", [](D & c) -> auto& { return c.gimbal_ack_timeout_s; }, "s",
            closed(0.2, 30), "... for this long")
        .number(
            "position_gain_per_s", [](D & c) -> auto& { return c.position_gain_per_s; }, "1/s",
            closed(0, 5), "position error gain of the velocity command")
        .number(
            "max_horizontal_speed_mps", [](D & c) -> auto& { return c.max_horizontal_speed_mps; },
            "m/s", leftOpen(0, 30), "horizontal command limit")
        .number(
            "max_vertical_speed_mps", [](D & c) -> auto& { return c.max_vertical_speed_mps; },
            "m/s", leftOpen(0, 5), "vertical command limit");
    return f;
  }();
  return fields;
}

DjiConfig djiConfigFromYaml(const std::string& yaml_text, const DjiConfig& base) {
  YAML::Node root;
  try {
    root = config::loadYamlDocument(yaml_text);
  } catch (const YAML::Exception& e) {
    throw std::invalid_argument(std::string("dji: malformed YAML: ") + e.what());
  }
  DjiConfig c = base;
  if (!root || root.IsNull()) return c;
  if (!root.IsMap()) throw std::invalid_argument("dji: expected a map of settings");
  // Accept the whole `dji:` block too (a document whose only key is `dji`).
  if (root.size() == 1 && root.begin()->first.IsScalar() && root.begin()->first.Scalar() == "dji") {
    root = root.begin()->second;
    if (!root || root.IsNull()) return c;
    if (!root.IsMap()) throw std::invalid_argument("dji: expected a map of settings");
  }
  djiConfigFields().read(root, "dji", c);
  // Credentials often live outside the shared config file (a secret drop-in, a CLI flag):
  // absent ones are left to makeDjiVehicle(), which refuses them; everything else is checked.
  DjiConfig check = c;
  if (check.app_id == 0) check.app_id = 1;
  if (check.app_key.empty()) check.app_key = "set-later";
  if (const auto error = check.validate()) throw std::invalid_argument(*error);
  return c;
}

}  // namespace cinepilot::control
