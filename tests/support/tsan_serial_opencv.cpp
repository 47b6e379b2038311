// Linked into every gtest executable of a ThreadSanitizer build only (cinepilot_add_test,
// CINEPILOT_SANITIZE=thread). OpenCV's thread pool is libtbb (oneTBB, uninstrumented): TSan
// cannot see how a cv::parallel_for_ region (NanoDet's forward pass in cv::dnn, CSRT's feature
// extraction) is handed to a TBB worker and joined, so every such call was reported as a race
// on OpenCV's own buffers between the test thread and a worker created in libtbb.so.12 (24 Dec:
// 9 report files from the vision and sim tests, only OpenCV frames on the worker side, and each
// DNN test ran ~100x slower). On the calling thread, OpenCV's work is ordered by the test's and
// the pipeline's own synchronisation, which is what TSan is here to check; the executable does
// the same under TSan (src/app/app.cpp). Release and ASan builds keep the pool.
#include <gtest/gtest.h>
#include <opencv2/core.hpp>

namespace {

class SerialOpenCv : public ::testing::Environment {
 public:
  void SetUp() override { cv::setNumThreads(0); }
};

// gtest_main runs RUN_ALL_TESTS after static initialisation, so the environment is registered
// before any test; gtest owns and deletes it.
[[maybe_unused]] ::testing::Environment* const kSerialOpenCv =
    ::testing::AddGlobalTestEnvironment(new SerialOpenCv);

}  // namespace
