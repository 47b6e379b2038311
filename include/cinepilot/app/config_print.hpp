#pragma once
/// @file
/// Whole-program views of the config field lists: the check of the adapter sections that are
/// kept as text until the app builds those parts (`camera:`, `dji:`, `replay:`), the
/// effective configuration (`cinepilot --print-config`) and the reference page docs/config.md
/// (`cinepilot --print-config-markdown`), all generated from the same lists the loaders read.

#include <string>

#include "cinepilot/runtime/app_config.hpp"
#include "cinepilot/sim/scenario.hpp"

namespace cinepilot::app {

/// Parses the `camera:`, `dji:` and `replay:` sections of `config` with their loaders, so a
/// bad key there is refused before any work even when the run does not use that part.
/// @throws std::invalid_argument naming the key.
void checkAdapterSections(const runtime::AppConfig& config);

/// Every section of `config` (and the scenario, when given) as YAML with the effective values,
/// each line commented with unit and range. The output is itself a valid config file (the
/// scenario part a valid scenario file's scalar keys).
std::string effectiveConfigYaml(const runtime::AppConfig& config, const sim::Scenario* scenario);

/// docs/config.md: every key of every section and of scenario files with default, unit, range
/// and meaning (defaults: the flight program's, `runtime::AppConfig{}` and the built-in default
/// scenario).
std::string configReferenceMarkdown();

}  // namespace cinepilot::app
