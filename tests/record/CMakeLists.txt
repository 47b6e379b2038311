# record tests: BagRecorder -> bag -> BagReplay round trips, errors, foreign bags. The
# Python parts need Debian's /usr/bin/python3 with python3-rosbag (+ python3-sensor-msgs,
# python3-geometry-msgs for the external bag); the real-data case reads ../shared/data beside
# the checkout. Each is skipped with a message when its input is missing.
find_package(nlohmann_json REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)

cinepilot_add_test(record bag LIBS cinepilot::record ${CINEPILOT_ROS1_LIBRARIES}
  nlohmann_json::nlohmann_json ${OpenCV_LIBS} TIMEOUT 240)
target_include_directories(record_bag_test SYSTEM PRIVATE ${CINEPILOT_ROS1_INCLUDE_DIRS})
target_compile_definitions(record_bag_test PRIVATE
  CINEPILOT_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")
# tools/ is configured after tests/, so vlp16_dump is looked for at run time where it is
# built (synthetic points when it is not).
target_compile_definitions(record_bag_test PRIVATE
  CINEPILOT_VLP16_DUMP="${CMAKE_BINARY_DIR}/tools/vlp16_dump/vlp16_dump")

# The sample flight written by BagRecorder, then read by ROS's own Python rosbag: topics,
# types, counts (makeSample(120 states, 6 scans, 9 frames)), frames, fields, TF tree.
add_executable(record_write_sample_bag ${CMAKE_CURRENT_SOURCE_DIR}/write_sample_bag.cpp)
target_link_libraries(record_write_sample_bag PRIVATE cinepilot::record)
cinepilot_target_defaults(record_write_sample_bag)
if(EXISTS /usr/bin/python3)
  add_test(NAME record_python_rosbag_check
    COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tools/bag/check_bag.py
      ${CMAKE_CURRENT_BINARY_DIR}/python_check_sample.bag
      --expect /cinepilot/meta=1 --expect /tf_static=1
      --expect /cinepilot/odometry=120 --expect /cinepilot/vehicle/state=120
      --expect /cinepilot/gimbal=120 --expect /tf=120 --expect /truth/vehicle/odometry=120
      --expect /cinepilot/lidar/points=6 --expect /cinepilot/exact_stamps=15
      --expect /cinepilot/camera/image=9 --expect /cinepilot/camera/image/compressed=0 --expect /cinepilot/camera/camera_info=9
      --expect /cinepilot/track/box=9 --expect /cinepilot/actor/pose=9
      --expect /cinepilot/actor/forecast=9 --expect /cinepilot/gimbal/command=9
      --expect /truth/camera/box=9 --expect /cinepilot/plan=2 --expect /cinepilot/setpoint=20
      --expect /cinepilot/map/occupied=3 --expect /cinepilot/lidar/packets=5
      --expect /truth/actor/pose=10
      --write-with $<TARGET_FILE:record_write_sample_bag>)
  set_tests_properties(record_python_rosbag_check PROPERTIES LABELS record TIMEOUT 120
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
endif()
# bag_test.cpp includes ROS 1 message headers: C++17, see src/record/CMakeLists.txt.
set_source_files_properties(bag_test.cpp PROPERTIES COMPILE_OPTIONS "-std=gnu++17")

# A lossless lock-step simulated run, recorded, then replayed from the bag alone: the replay
# must reproduce every plan and frame estimate bit for bit.
cinepilot_add_test(record replay_e2e LIBS cinepilot::record cinepilot::sim cinepilot::runtime TIMEOUT 300)

# Real sensors (VLP-16 capture, UAV123 footage, fixed pose) recorded through the CLI:
# camera_info and the camera mount from the camera: calibration or the 80-degree fallback;
# the bag replays into a map.
if(TARGET cinepilot AND EXISTS /usr/bin/python3)
  add_test(NAME Record.RealCameraInfoAndReplay
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/real_camera_record_test.sh $<TARGET_FILE:cinepilot>
                   ${PROJECT_SOURCE_DIR})
  set_tests_properties(Record.RealCameraInfoAndReplay PROPERTIES LABELS "record;app"
    SKIP_RETURN_CODE 77 TIMEOUT 300)
endif()

# Sanitizer builds: CINEPILOT_TEST_TIMEOUT_SCALE (cmake/CinepilotHelpers.cmake).
cinepilot_scale_test_timeouts()
