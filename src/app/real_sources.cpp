// Building the real sensors, the DJI adapter and the real camera's vision stage.
#include <memory>
#include <optional>
#include <stdexcept>

#include <opencv2/core/utils/logger.hpp>

#include "cinepilot/control/dji_vehicle.hpp"
#include "cinepilot/core/log.hpp"
#include "cinepilot/drivers/camera_calibration.hpp"
#include "cinepilot/drivers/camera_source.hpp"
#include "cinepilot/drivers/vlp16_source.hpp"
#include "sources.hpp"

namespace cinepilot::app {
namespace {

// The vision stage for a real camera, built at the first frame: only then is the stream's size
// known, which the fallback pinhole (no `camera:` calibration) and the size check need.
class CameraVisionStage final : public runtime::ActorStage {
 public:
  CameraVisionStage(const runtime::AppConfig& config, std::shared_ptr<vision::Detector> detector,
                    const runtime::VisionStage::Config& stage_config,
                    const drivers::CameraCalibration& calibration, bool* fallback)
      : localizer_(config.vision.localizer),
        detector_(std::move(detector)),
        stage_config_(stage_config),
        calibration_(calibration),
        fallback_(fallback) {}

  runtime::ActorStageOutput step(const CameraImage& image,
                                 const std::optional<VehicleState>& state) override {
    if (!stage_) build(image.bgr.cols, image.bgr.rows);
    return stage_->step(image, state);
  }
  std::string name() const override { return "vision"; }

 private:
  void build(int width, int height) {
    if (width <= 0 || height <= 0) throw std::runtime_error("camera: the first frame is empty");
    const drivers::ResolvedCameraCalibration resolved =
        drivers::resolveCameraCalibration(calibration_, width, height);
    if (resolved.is_fallback) {
      log::warn("camera: no calibration in the config's camera: section; using a pinhole of 80 "
                "deg horizontal field of view at {}x{} (ground positions will be off by the "
                "lens's real field of view; see docs/sensors.md)",
                width, height);
    }
    if (fallback_) *fallback_ = resolved.is_fallback;
    runtime::VisionStage::Config cfg = stage_config_;
    cfg.mount.T_G_C = resolved.calibration.T_G_C();
    auto undistorter = std::make_shared<drivers::Undistorter>(resolved.calibration);
    runtime::VisionStage::Undistort undistort;
    if (!resolved.is_fallback) {
      undistort = [undistorter](const cv::Mat& in) {
        cv::Mat out;
        if (!undistorter->undistort(in, &out)) {
          throw std::runtime_error("camera: a frame of another size than the calibration's");
        }
        return out;
      };
    }
    stage_ = std::make_unique<runtime::VisionStage>(localizer_, undistorter->outputModel(),
                                                    detector_, cfg, undistort);
  }

  vision::ActorLocalizerConfig localizer_;
  std::shared_ptr<vision::Detector> detector_;
  runtime::VisionStage::Config stage_config_;
  drivers::CameraCalibration calibration_;
  bool* fallback_;
  std::unique_ptr<runtime::VisionStage> stage_;
};

}  // namespace

std::unique_ptr<ScanSource> makeLidarSource(const std::string& uri, const runtime::AppConfig& /*config*/,
                                            const SourceOptions& options) {
  return drivers::makeVlp16Source(uri, drivers::Vlp16DecoderConfig{}, options);
}

std::unique_ptr<FrameSource> makeCameraSource(const std::string& uri, double fps,
                                              const SourceOptions& options) {
  // OpenCV logs every backend it tries on a file it cannot open (several lines on stderr);
  // the one-line reason below says it all.
  const cv::utils::logging::LogLevel level =
      cv::utils::logging::setLogLevel(cv::utils::logging::LOG_LEVEL_SILENT);
  try {
    std::unique_ptr<FrameSource> source = drivers::makeFrameSource(uri, options, fps);
    cv::utils::logging::setLogLevel(level);
    return source;
  } catch (const std::runtime_error& e) {
    cv::utils::logging::setLogLevel(level);
    // A file no backend can decode is a bad input (exit 2); a device that does not open is a
    // part that cannot start (exit 1).
    if (uri.rfind("file:", 0) == 0) throw std::invalid_argument(e.what());
    throw;
  } catch (...) {
    cv::utils::logging::setLogLevel(level);
    throw;
  }
}

std::unique_ptr<control::FlightInterface> makeDjiFlight(const runtime::AppConfig& config) {
  const control::DjiConfig dji = control::djiConfigFromYaml(config.dji_yaml, control::DjiConfig{});
  std::string error;
  std::unique_ptr<control::DjiVehicle> v = control::makeDjiVehicle(dji, &error);
  if (!v) throw std::runtime_error("--flight dji: " + error);
  return v;
}

std::unique_ptr<runtime::ActorStage> makeCameraVisionStage(
    const runtime::AppConfig& config, std::shared_ptr<vision::Detector> detector,
    const runtime::VisionStage::Config& stage_config, bool* fallback) {
  const drivers::CameraCalibration calibration =
      drivers::cameraCalibrationFromYaml(config.camera_yaml);
  return std::make_unique<CameraVisionStage>(config, std::move(detector), stage_config,
                                             calibration, fallback);
}

}  // namespace cinepilot::app
