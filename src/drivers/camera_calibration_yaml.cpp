// Readers for CameraCalibration: the `camera:` YAML section (yaml-cpp, linked PRIVATE) and the
// cv::FileStorage file OpenCV's calibration tools write.
#include <cmath>
#include <initializer_list>
#include <stdexcept>
#include <string>
#include <vector>

#include <yaml-cpp/yaml.h>
#include <opencv2/core/persistence.hpp>

#include "cinepilot/core/config_fields.hpp"
#include "cinepilot/drivers/camera_calibration.hpp"

namespace cinepilot::drivers {

const config::Fields<CameraCalibration>& cameraCalibrationFields() {
  using config::closed;
  using C = CameraCalibration;
  static const config::Fields<CameraCalibration> fields = [] {
    config::Fields<CameraCalibration> f;
    config::FieldInfo distortion;
    distortion.key = "distortion";
    distortion.kind = config::Kind::kRealList;
    distortion.min_size = 4;
    distortion.max_size = 5;
    distortion.range = closed(-1e6, 1e6);
    distortion.doc = "plumb-bob coefficients [k1, k2, p1, p2, k3] (k3 optional)";
    f.number(
         "width", [](C & c) -> auto& { return c.width_px; }, "px", closed(0, 65535),
         "image width the intrinsics are for (0: no intrinsics given)")
        .number(
            "height", [](C & c) -> auto& { return c.height_px; }, "px", closed(0, 65535),
            "image height")
        .number(
            "fx", [](C & c) -> auto& { return c.fx_px; }, "px", closed(0, 1e6), "focal length x")
        .number(
            "fy", [](C & c) -> auto& { return c.fy_px; }, "px", closed(0, 1e6), "focal length y")
        .number(
            "cx", [](C & c) -> auto& { return c.cx_px; }, "px", closed(0, 65535),
            "principal point x, inside the image")
        .number(
            "cy", [](C & c) -> auto& { return c.cy_px; }, "px", closed(0, 65535),
            "principal point y, inside the image")
        .custom(
            distortion,
            [](const C& c) -> config::Value {
              return std::vector<double>(c.distortion.begin(), c.distortion.end());
            },
            [](C& c, const config::Value& v) {
              const auto& d = std::get<std::vector<double>>(v);
              c.distortion = {0, 0, 0, 0, 0};
              for (std::size_t i = 0; i < d.size() && i < 5; ++i) c.distortion[i] = d[i];
            })
        .section("mount", "the camera on the gimbal, T_G_C")
        .vector(
            "mount.xyz", [](C & c) -> auto& { return c.mount_xyz_m; }, 3, "m", closed(-10, 10),
            "optical centre in the gimbal frame")
        .vector(
            "mount.rpy_deg", [](C & c) -> auto& { return c.mount_rpy_rad; }, 3, "deg",
            closed(-360, 360), "roll, pitch, yaw", M_PI / 180.0);
    return f;
  }();
  return fields;
}

CameraCalibration cameraCalibrationFromYaml(const std::string& camera_section_yaml,
                                            const CameraCalibration& base) {
  CameraCalibration c = base;
  YAML::Node node;
  try {
    node = config::loadYamlDocument(camera_section_yaml);
  } catch (const YAML::Exception& e) {
    throw std::invalid_argument(std::string("camera config: malformed YAML: ") + e.what());
  }
  // A whole config document (or one holding only `camera:`) is accepted too: "camera" is
  // never a key inside the section itself.
  if (node.IsMap() && node["camera"]) node = node["camera"];
  cameraCalibrationFields().read(node, "camera", c);
  if (const auto e = cameraCalibrationFields().check(c, "camera")) throw std::invalid_argument(*e);
  // All or none of the intrinsics, the principal point inside the image.
  if (const std::string e = c.validate(); !e.empty()) throw std::invalid_argument(e);
  return c;
}

CameraCalibration cameraCalibrationFromOpenCvFile(const std::string& path,
                                                  const CameraCalibration& base) {
  const auto bad = [&](const std::string& what) {
    return std::invalid_argument("camera calibration file '" + path + "': " + what);
  };
  cv::FileStorage fs;
  try {
    if (!fs.open(path, cv::FileStorage::READ)) throw bad("cannot be opened");
  } catch (const cv::Exception& e) {
    throw bad(std::string("cannot be parsed: ") + e.what());
  }
  const auto firstOf = [&](std::initializer_list<const char*> names) {
    for (const char* n : names) {
      const cv::FileNode node = fs[n];
      if (!node.empty()) return node;
    }
    return cv::FileNode();
  };
  CameraCalibration c = base;
  try {
    cv::Mat K, D;
    const cv::FileNode kn = firstOf({"camera_matrix", "cameraMatrix"});
    const cv::FileNode dn = firstOf({"distortion_coefficients", "dist_coeffs", "distCoeffs"});
    if (kn.empty()) throw bad("no camera_matrix / cameraMatrix entry");
    if (dn.empty()) throw bad("no distortion_coefficients / dist_coeffs entry");
    kn >> K;
    dn >> D;
    if (K.rows != 3 || K.cols != 3) throw bad("the camera matrix is not 3x3");
    K.convertTo(K, CV_64F);
    D.convertTo(D, CV_64F);
    D = D.reshape(1, 1);
    if (D.cols < 4) throw bad("fewer than 4 distortion coefficients");
    for (int i = 5; i < D.cols; ++i) {
      if (D.at<double>(0, i) != 0) {
        throw bad(
            "more than 5 non-zero distortion coefficients (rational or thin-prism "
            "model); calibrate with the plumb-bob model (k1 k2 p1 p2 k3)");
      }
    }
    c.fx_px = K.at<double>(0, 0);
    c.fy_px = K.at<double>(1, 1);
    c.cx_px = K.at<double>(0, 2);
    c.cy_px = K.at<double>(1, 2);
    c.distortion = {0, 0, 0, 0, 0};
    for (int i = 0; i < std::min(5, D.cols); ++i) c.distortion[i] = D.at<double>(0, i);
    const cv::FileNode w = fs["image_width"], h = fs["image_height"];
    const cv::FileNode res = firstOf({"cameraResolution", "camera_resolution"});
    if (!w.empty() && !h.empty()) {
      c.width_px = static_cast<int>(w);
      c.height_px = static_cast<int>(h);
    } else if (!res.empty() && res.isSeq() && res.size() == 2) {
      c.width_px = static_cast<int>(res[0]);
      c.height_px = static_cast<int>(res[1]);
    } else {
      throw bad("no image_width + image_height or cameraResolution entry");
    }
  } catch (const cv::Exception& e) {
    throw bad(std::string("bad entry: ") + e.what());
  }
  if (const std::string e = c.validate(); !e.empty()) throw bad(e);
  return c;
}

}  // namespace cinepilot::drivers
