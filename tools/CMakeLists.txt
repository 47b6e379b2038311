# Benchmarks (not tests) and developer tools. Each lives in its own folder.
if(CINEPILOT_BUILD_BENCHMARKS)
  cinepilot_optional_subdirectory(bench)
endif()
if(CINEPILOT_BUILD_APP)
  cinepilot_optional_subdirectory(vision_replay)
  cinepilot_optional_subdirectory(heading)
endif()
