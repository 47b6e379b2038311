cinepilot_add_test(planning costs LIBS cinepilot::planning TIMEOUT 60)
cinepilot_add_test(planning planner LIBS cinepilot::planning TIMEOUT 120)
cinepilot_add_test(planning config LIBS cinepilot::planning TIMEOUT 60)
cinepilot_add_test(planning allocation LIBS cinepilot::planning TIMEOUT 60)
