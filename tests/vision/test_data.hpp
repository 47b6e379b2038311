#pragma once
// Paths of the test data used by the vision tests.
#include <string>

namespace cinepilot::vision::test {

inline std::string sourceDir() { return CINEPILOT_SOURCE_DIR; }
inline std::string modelPath() { return sourceDir() + "/models/nanodet_m416_coco.onnx"; }
inline std::string referenceModelPath() {
  return std::string(CINEPILOT_SHARED_MODELS_DIR) + "/nanodet_m416_coco.onnx";
}
inline std::string vtestPath() { return "/usr/share/doc/opencv-doc/examples/data/vtest.avi"; }
inline std::string darknetImage(const std::string& name) {
  return "/usr/share/darknet/data/" + name;
}
inline const char* kFetchHint =
    "the converted detector model is missing: run `bash tools/models/fetch_models.sh` "
    "(tools/setup.sh does it)";

}  // namespace cinepilot::vision::test
