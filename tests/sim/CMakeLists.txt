foreach(t scenario world lidar actor vehicle camera detector)
  cinepilot_add_test(sim ${t} LIBS cinepilot::sim)
endforeach()

# The photo-billboard actor, including the real detector (NanoDet) on rendered frames.
find_package(OpenCV REQUIRED COMPONENTS imgcodecs)
cinepilot_add_test(sim photo_actor LIBS cinepilot::sim cinepilot::vision opencv_imgcodecs LABELS vision)
target_compile_definitions(sim_photo_actor_test PRIVATE CINEPILOT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# The closed loop with the real detector on the photo actor (label app: runs the executable).
if(TARGET cinepilot)
  add_test(NAME Sim.DnnClosedLoop
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/dnn_closed_loop_test.sh $<TARGET_FILE:cinepilot>
                   ${PROJECT_SOURCE_DIR} 6)
  set_tests_properties(Sim.DnnClosedLoop PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 600
                       LABELS "sim;app;vision")
endif()

# Sanitizer builds: CINEPILOT_TEST_TIMEOUT_SCALE (cmake/CinepilotHelpers.cmake).
cinepilot_scale_test_timeouts()
