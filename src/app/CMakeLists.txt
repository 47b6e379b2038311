# app: the composition (sources + stages + flight interface + the simulator's evaluator), the
# report, and the `cinepilot` executable on top. The only place that knows both the runtime and
# the simulator (or the real drivers).
find_package(CLI11 REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
find_package(nlohmann_json REQUIRED)
cinepilot_add_library(app
  SOURCES app.cpp evaluation.cpp report.cpp real_sources.cpp config_print.cpp run_options.cpp
  DEPS cinepilot::runtime cinepilot::sim cinepilot::drivers cinepilot::record
  PRIVATE_DEPS ${OpenCV_LIBS} nlohmann_json::nlohmann_json)
target_include_directories(cinepilot_app PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})

add_executable(cinepilot main.cpp)
target_link_libraries(cinepilot PRIVATE cinepilot::app CLI11::CLI11)
cinepilot_target_defaults(cinepilot)
install(TARGETS cinepilot RUNTIME DESTINATION bin)
