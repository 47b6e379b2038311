cinepilot_add_test(mapping occupancy_grid LIBS cinepilot::mapping)
cinepilot_add_test(mapping distance_map LIBS cinepilot::mapping)
cinepilot_add_test(mapping mapping_config LIBS cinepilot::mapping)
cinepilot_add_test(mapping hit_priority LIBS cinepilot::mapping TIMEOUT 60)
