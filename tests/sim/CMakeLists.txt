foreach(t scenario world lidar actor vehicle camera detector)
  cinepilot_add_test(sim ${t} LIBS cinepilot::sim)
endforeach()

# The photo-billboard actor, including the real detector (NanoDet) on rendered frames.
find_package(OpenCV REQUIRED COMPONENTS imgcodecs)
cinepilot_add_test(sim photo_actor LIBS cinepilot::sim cinepilot::vision opencv_imgcodecs LABELS vision)
target_compile_definitions(sim_photo_actor_test PRIVATE CINEPILOT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
