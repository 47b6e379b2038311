#pragma once
/// @file
/// Loading `PlannerConfig` from the `planner:` section of a YAML document, e.g.
/// @code{.yaml}
/// planner:
///   n: 100
///   dt: 0.1
///   alpha: [1, 1, 1]
///   lambda_obstacle: 20
/// @endcode
/// Keys are the `PlannerConfig` field names; `alpha` is a list of three numbers,
/// `cold_starts` a list of start names (`hover`, `quadratic_optimum`, `straight_line`,
/// `blended_ideal_path`). Numbers must be finite (`.inf`, `.nan` are refused); integer keys
/// take integral values only (`50`, `50.0` and `5e1` are 50; `2.5` is refused). Other
/// top-level sections are ignored (they belong to other modules).

#include <string>

#include "cinepilot/core/config_fields.hpp"
#include "cinepilot/planning/trajectory_planner.hpp"

namespace cinepilot::planning {

/// Every key of the `planner:` section with unit, range and meaning (docs/config.md); the
/// loader reads through it, and its ranges are PlannerConfig::validate()'s.
const config::Fields<PlannerConfig>& plannerConfigFields();

/// Parses `yaml_text`; keys missing from `planner:` keep `base`'s values, and a document
/// without a `planner` section returns `base`.
/// @throws std::invalid_argument as "planner.<key> = <value>: must be <rule>" for a value
///         of the wrong type or range, "planner.<key>: unknown key (known: ...)", or a value of the wrong type (a non-finite number, a non-integer for an integer
///         key), or a value that fails `PlannerConfig::validate()`; and for malformed YAML or
///         a `planner` entry that is not a map.
PlannerConfig plannerConfigFromYaml(const std::string& yaml_text, const PlannerConfig& base = {});

/// As `plannerConfigFromYaml` for the contents of the file at `path`.
/// @throws std::invalid_argument also if the file cannot be read.
PlannerConfig plannerConfigFromYamlFile(const std::string& path, const PlannerConfig& base = {});

}  // namespace cinepilot::planning
