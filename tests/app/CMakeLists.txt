# End-to-end tests: the pipeline as a library (determinism, a 20 s integration run) and the
# cinepilot executable's error handling.
# The composition library exists only with CINEPILOT_BUILD_APP=ON.
if(TARGET cinepilot_app)
  cinepilot_add_test(app pipeline LIBS cinepilot::app TIMEOUT 600)
  target_compile_definitions(app_pipeline_test PRIVATE
    CINEPILOT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()
if(TARGET cinepilot)
  find_package(nlohmann_json REQUIRED)  # reads report.json
  cinepilot_add_test(app cli LIBS cinepilot::core nlohmann_json::nlohmann_json)
  target_compile_definitions(app_cli_test PRIVATE
    CINEPILOT_EXE="$<TARGET_FILE:cinepilot>" CINEPILOT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_dependencies(app_cli_test cinepilot)
  # Every key of every field list, probed in the loaders and through the executable.
  find_package(yaml-cpp REQUIRED)
  cinepilot_add_test(app config_probe LIBS cinepilot::app yaml-cpp TIMEOUT 1200)
  target_compile_definitions(app_config_probe_test PRIVATE CINEPILOT_EXE="$<TARGET_FILE:cinepilot>")
  add_dependencies(app_config_probe_test cinepilot)
endif()
# The real-sensor path end to end with no hardware (loopback UDP + real footage + fixed pose).
if(TARGET cinepilot)  # vlp16_send is defined later in tools/, resolved at generate time
  add_test(NAME App.LivePathEndToEnd
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/live_path_test.sh $<TARGET_FILE:cinepilot>
                   $<TARGET_FILE:vlp16_send> ${PROJECT_SOURCE_DIR})
  set_tests_properties(App.LivePathEndToEnd PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 180
                       LABELS "app;live")
endif()
# Record a lock-step simulated run and replay the bag: the plans must come out bit for bit.
if(TARGET cinepilot)
  add_test(NAME App.RecordReplayIsExact
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/record_replay_test.sh $<TARGET_FILE:cinepilot> 6)
  set_tests_properties(App.RecordReplayIsExact PROPERTIES TIMEOUT 300 LABELS "app;record")
endif()
# Issue 12's bad-input bar on the executable: each of ~260 bad inputs exits 2 with one line.
if(TARGET cinepilot)
  cinepilot_add_test(app bad_input_probe LIBS cinepilot::core TIMEOUT 600)
  target_compile_definitions(app_bad_input_probe_test PRIVATE
    CINEPILOT_EXE="$<TARGET_FILE:cinepilot>" CINEPILOT_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    CINEPILOT_TEST_TIMEOUT_SCALE=${CINEPILOT_TEST_TIMEOUT_SCALE})
  add_dependencies(app_bad_input_probe_test cinepilot)
endif()

# Sanitizer builds: CINEPILOT_TEST_TIMEOUT_SCALE (cmake/CinepilotHelpers.cmake).
cinepilot_scale_test_timeouts()
