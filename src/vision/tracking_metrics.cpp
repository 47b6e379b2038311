#include "cinepilot/vision/tracking_metrics.hpp"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <limits>

#include "cinepilot/vision/dnn_detector.hpp"

namespace cinepilot::vision {

namespace {

bool isSeparator(char c) { return c == ',' || c == '\t' || c == ' ' || c == '\r' || c == ';'; }

/// Splits on any run of separators; "1, 2" and "1,,2" are both two fields so a mixed
/// comma + space file parses the same as a pure one.
std::vector<std::string> splitFields(const std::string& line) {
  std::vector<std::string> out;
  std::string cur;
  for (char c : line) {
    if (isSeparator(c)) {
      if (!cur.empty()) out.push_back(cur), cur.clear();
    } else {
      cur += c;
    }
  }
  if (!cur.empty()) out.push_back(cur);
  return out;
}

bool parseNumber(const std::string& s, double& v) {
  const char* b = s.c_str();
  char* e = nullptr;
  errno = 0;
  v = std::strtod(b, &e);
  return e != b && *e == '\0' && errno != ERANGE;
}

}  // namespace

std::vector<std::optional<cv::Rect2d>> parseGroundTruth(std::istream& in, const std::string& name) {
  std::vector<std::optional<cv::Rect2d>> out;
  std::string line;
  int line_no = 0;
  int blank_run_start = 0;  // first blank line of the current run of blank lines (0: none)
  while (std::getline(in, line)) {
    ++line_no;
    const std::vector<std::string> f = splitFields(line);
    if (f.empty()) {
      if (!blank_run_start) blank_run_start = line_no;
      continue;
    }
    if (blank_run_start) {
      throw GroundTruthParseError(
          name + ":" + std::to_string(blank_run_start) + ": empty line before the end of the file",
          blank_run_start);
    }
    if (f.size() != 4) {
      throw GroundTruthParseError(name + ":" + std::to_string(line_no) + ": expected 4 numbers " +
                                      "x,y,w,h, got " + std::to_string(f.size()) + " fields: '" +
                                      line + "'",
                                  line_no);
    }
    double v[4];
    for (int i = 0; i < 4; ++i) {
      if (!parseNumber(f[static_cast<size_t>(i)], v[i])) {
        throw GroundTruthParseError(name + ":" + std::to_string(line_no) + ": '" +
                                        f[static_cast<size_t>(i)] + "' is not a number",
                                    line_no);
      }
    }
    const bool absent = std::isnan(v[0]) || std::isnan(v[1]) || std::isnan(v[2]) ||
                        std::isnan(v[3]) || !(v[2] > 0) || !(v[3] > 0);
    if (!absent && !(std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]) &&
                     std::isfinite(v[3]))) {
      throw GroundTruthParseError(name + ":" + std::to_string(line_no) + ": infinite value",
                                  line_no);
    }
    out.push_back(absent ? std::nullopt
                         : std::optional<cv::Rect2d>(cv::Rect2d(v[0], v[1], v[2], v[3])));
  }
  if (in.bad()) throw GroundTruthParseError(name + ": read error", line_no);
  return out;
}

std::vector<std::optional<cv::Rect2d>> loadGroundTruth(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw GroundTruthParseError(path + ": cannot open", 0);
  return parseGroundTruth(in, path);
}

double centreDistance(const cv::Rect2d& a, const cv::Rect2d& b) {
  return std::hypot(a.x + 0.5 * a.width - (b.x + 0.5 * b.width),
                    a.y + 0.5 * a.height - (b.y + 0.5 * b.height));
}

OnePassMetrics evaluateOnePass(const std::vector<std::optional<cv::Rect2d>>& predicted,
                               const std::vector<std::optional<cv::Rect2d>>& truth,
                               const OnePassOptions& o) {
  if (!(o.auc_threshold_step > 0 && o.auc_threshold_step <= 1)) {
    throw std::invalid_argument("auc_threshold_step must be in (0, 1]");
  }
  OnePassMetrics m;
  // Thresholds 0, step, ..., 1 (the last one included when step divides 1).
  const int n_thr = static_cast<int>(std::floor(1.0 / o.auc_threshold_step + 1e-9)) + 1;
  m.auc_thresholds = n_thr;
  std::vector<int> success_count(static_cast<size_t>(n_thr), 0);
  int precise = 0, success = 0;
  double err_sum = 0;
  const size_t n = std::min(predicted.size(), truth.size());
  for (size_t i = 0; i < n; ++i) {
    if (!truth[i]) {
      ++m.frames_absent;
      continue;
    }
    ++m.frames_scored;
    if (!predicted[i]) continue;  // no box: error infinite, IoU 0 (fails every threshold)
    ++m.frames_tracked;
    const double err = centreDistance(*predicted[i], *truth[i]);
    const double ov = iou(*predicted[i], *truth[i]);
    err_sum += err;
    if (err <= o.precision_threshold_px) ++precise;
    if (ov > o.success_iou) ++success;
    for (int t = 0; t < n_thr; ++t) {
      if (ov > t * o.auc_threshold_step) ++success_count[static_cast<size_t>(t)];
    }
  }
  const double d = m.frames_scored > 0 ? m.frames_scored : 1;
  m.precision = precise / d;
  m.success = success / d;
  m.tracked_fraction = m.frames_tracked / d;
  m.mean_centre_error_px =
      m.frames_tracked > 0 ? err_sum / m.frames_tracked : std::numeric_limits<double>::quiet_NaN();
  double sum = 0;
  for (int c : success_count) {
    m.success_curve.push_back(c / d);
    sum += c / d;
  }
  m.auc = sum / n_thr;
  return m;
}

LossSummary summarizeLosses(const std::vector<TrackFrame>& frames) {
  LossSummary s;
  bool acquired = false, lost = false;
  double lost_since_s = 0, last_stamp_s = -std::numeric_limits<double>::infinity();
  for (const TrackFrame& f : frames) {
    if (!std::isfinite(f.stamp_s) || f.stamp_s < last_stamp_s) continue;
    last_stamp_s = f.stamp_s;
    ++s.frames;
    if (f.held) {
      ++s.frames_held;
      if (lost) {
        const double d = f.stamp_s - lost_since_s;
        s.reacquire_s.push_back(d);
        s.longest_loss_s = std::max(s.longest_loss_s, d);
        lost = false;
      }
      acquired = true;
    } else if (acquired && !lost) {
      lost = true;
      lost_since_s = f.stamp_s;
      ++s.losses;
    }
  }
  if (lost) {
    s.lost_at_end = true;
    s.open_loss_s = last_stamp_s - lost_since_s;
    s.longest_loss_s = std::max(s.longest_loss_s, s.open_loss_s);
  }
  return s;
}

}  // namespace cinepilot::vision
