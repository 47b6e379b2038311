# Vision tests. Data: Debian opencv-doc (vtest.avi) and darknet (photos); the converted model
# models/nanodet_m416_coco.onnx (tools/models/fetch_models.sh) and the reference conversion in
# ../shared/models beside the checkout.
set(_vision_defs
  CINEPILOT_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  CINEPILOT_SHARED_MODELS_DIR="${PROJECT_SOURCE_DIR}/../shared/models"
  CINEPILOT_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")
foreach(name detector tracker loss_policy stopped_actor tracking_eval ground_projector actor_filter gimbal localizer config)
  cinepilot_add_test(vision ${name} LIBS cinepilot::vision TIMEOUT 120)
  target_compile_definitions(vision_${name}_test PRIVATE ${_vision_defs})
endforeach()

# The heading network is evaluated on crops the simulator renders (tests may use sim; the
# vision library itself does not depend on it).
if(TARGET cinepilot_sim)
  cinepilot_add_test(vision heading LIBS cinepilot::vision cinepilot::sim TIMEOUT 120)
  target_compile_definitions(vision_heading_test PRIVATE ${_vision_defs})
endif()

# Closed loop: a biker that stops must get a calm, held shot (drone path and speed after the
# stop; docs/vision.md). Needs the executable.
if(TARGET cinepilot)
  add_test(NAME Vision.StoppedActorClosedLoop
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/stopped_actor_closed_loop_test.sh $<TARGET_FILE:cinepilot>)
  set_tests_properties(Vision.StoppedActorClosedLoop PROPERTIES TIMEOUT 300 LABELS "vision;app")
  # An actor passing behind trunks is coasted through and found again (docs/vision.md).
  add_test(NAME Vision.OcclusionClosedLoop
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/occlusion_closed_loop_test.sh $<TARGET_FILE:cinepilot>
                   ${PROJECT_SOURCE_DIR})
  set_tests_properties(Vision.OcclusionClosedLoop PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77
                       LABELS "vision;app")
endif()

# Sanitizer builds: CINEPILOT_TEST_TIMEOUT_SCALE (cmake/CinepilotHelpers.cmake).
cinepilot_scale_test_timeouts()
