find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
find_package(yaml-cpp REQUIRED)

# The built-in default scenario is config/scenarios/default.yaml, embedded at configure time.
set(_default_yaml ${PROJECT_SOURCE_DIR}/config/scenarios/default.yaml)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${_default_yaml})
file(READ ${_default_yaml} CINEPILOT_DEFAULT_SCENARIO_YAML)
configure_file(default_scenario.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/default_scenario.cpp @ONLY)

# Depends on the headers of vision::Detector and control::FlightInterface only (both are
# header-only interfaces under include/, on cinepilot::core's include path).
cinepilot_add_library(sim
  SOURCES
    scenario.cpp
    ${CMAKE_CURRENT_BINARY_DIR}/default_scenario.cpp
    world.cpp
    lidar_simulator.cpp
    actor_simulator.cpp
    actor_figure.cpp
    camera_simulator.cpp
    simulated_detector.cpp
    sim_vehicle.cpp
    simulated_world.cpp
  DEPS cinepilot::core ${OpenCV_LIBS}
  PRIVATE_DEPS yaml-cpp)
target_include_directories(cinepilot_sim SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})

# Developer tool: times the LiDAR and camera simulators (and writes sample frames).
if(CINEPILOT_BUILD_BENCHMARKS)
  find_package(OpenCV REQUIRED COMPONENTS imgcodecs)
  add_executable(sim_bench tools/sim_bench.cpp)
  target_link_libraries(sim_bench PRIVATE cinepilot::sim opencv_imgcodecs)
  cinepilot_target_defaults(sim_bench)
endif()
