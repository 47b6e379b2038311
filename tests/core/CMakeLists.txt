cinepilot_add_test(core core LIBS cinepilot::core)
