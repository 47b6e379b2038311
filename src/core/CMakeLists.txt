find_package(spdlog REQUIRED)
find_package(yaml-cpp REQUIRED)  # config_fields.cpp: the generic config reader
cinepilot_add_library(core
  SOURCES types.cpp camera_model.cpp primitive_field.cpp log.cpp pose_buffer.cpp atomic_file.cpp
          config_fields.cpp
  DEPS Eigen3::Eigen spdlog::spdlog Threads::Threads
  PRIVATE_DEPS yaml-cpp)
