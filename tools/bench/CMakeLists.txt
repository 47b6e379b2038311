# Each benchmark in its own folder: tools/bench/<name>/CMakeLists.txt
cinepilot_optional_subdirectory(mapping_bench)
cinepilot_optional_subdirectory(planner_bench)
cinepilot_optional_subdirectory(vision_bench)
cinepilot_optional_subdirectory(runtime_bench)
