# render_detect: renders the simulator's actor over a grid of distances, tilts, headings and
# classes and runs the real detector (NanoDet) on every frame: the detection rate on rendered
# frames (docs/sim.md, "Photo actor"). Needs the sim and vision libraries.
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
find_package(nlohmann_json REQUIRED)
add_executable(render_detect render_detect.cpp)
target_link_libraries(render_detect PRIVATE cinepilot::sim cinepilot::vision opencv_imgcodecs nlohmann_json::nlohmann_json)
cinepilot_target_defaults(render_detect)
