cinepilot_add_test(core core LIBS cinepilot::core)
cinepilot_add_test(core pose_buffer LIBS cinepilot::core)
find_package(yaml-cpp REQUIRED)  # the test builds its YAML nodes directly
cinepilot_add_test(core config_fields LIBS cinepilot::core yaml-cpp)
