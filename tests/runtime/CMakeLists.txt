cinepilot_add_test(runtime spsc_ring LIBS cinepilot::runtime TIMEOUT 60)
cinepilot_add_test(runtime snapshot LIBS cinepilot::runtime TIMEOUT 60)
cinepilot_add_test(runtime clock LIBS cinepilot::runtime TIMEOUT 60)
cinepilot_add_test(runtime systemd_notify LIBS cinepilot::runtime TIMEOUT 60)
