# Heading-network dataset renderer (needs the simulator).
if(TARGET cinepilot_sim)
  find_package(CLI11 REQUIRED)
  add_executable(render_heading_crops render_heading_crops.cpp)
  target_link_libraries(render_heading_crops PRIVATE cinepilot::sim CLI11::CLI11)
  cinepilot_target_defaults(render_heading_crops)
endif()
