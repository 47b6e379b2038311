cinepilot_add_test(planning costs LIBS cinepilot::planning TIMEOUT 60)
cinepilot_add_test(planning planner LIBS cinepilot::planning TIMEOUT 120)
cinepilot_add_test(planning config LIBS cinepilot::planning TIMEOUT 60)
cinepilot_add_test(planning inflation LIBS cinepilot::planning TIMEOUT 60)
# The allocation test interposes malloc, which cannot coexist with the sanitizers' allocator.
if(NOT CINEPILOT_SANITIZE)
  cinepilot_add_test(planning allocation LIBS cinepilot::planning TIMEOUT 60)
endif()
