foreach(t scenario world lidar actor vehicle camera detector)
  cinepilot_add_test(sim ${t} LIBS cinepilot::sim)
endforeach()
