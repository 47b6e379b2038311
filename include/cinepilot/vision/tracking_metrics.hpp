#pragma once
/// @file
/// One-pass evaluation (OTB / UAV123 "OPE") of a single-target tracker against hand-annotated
/// boxes: precision at a centre-error threshold, success rate at an IoU threshold and the area
/// under the success plot; plus the ground-truth file parser.

#include <istream>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace cinepilot::vision {

/// A malformed ground-truth file; `line()` is 1-based.
class GroundTruthParseError : public std::runtime_error {
 public:
  GroundTruthParseError(const std::string& what, int line)
      : std::runtime_error(what), line_(line) {}
  int line() const { return line_; }

 private:
  int line_;
};

/// One box per line, `x,y,w,h` separated by commas, tabs and/or spaces (pixels, top-left
/// origin). A row with a NaN or a zero/negative width or height means "target absent"
/// (nullopt). Empty lines (and a trailing newline) are skipped only at the end of the file; an
/// empty line in the middle is an error, since it would shift every later frame.
/// @param name used in error messages (e.g. the path).
/// @throws GroundTruthParseError naming the file and line for anything else.
std::vector<std::optional<cv::Rect2d>> parseGroundTruth(std::istream& in,
                                                        const std::string& name = "groundtruth");
/// Reads and parses a file. @throws GroundTruthParseError (also when it cannot be opened).
std::vector<std::optional<cv::Rect2d>> loadGroundTruth(const std::string& path);

struct OnePassOptions {
  double precision_threshold_px = 20.0;  ///< centre error <= this counts as precise
  double success_iou = 0.5;              ///< IoU > this counts as a success
  /// Success-plot thresholds 0, step, 2 step, ... 1 (OTB uses 0.05, i.e. 21 thresholds).
  double auc_threshold_step = 0.05;
};

struct OnePassMetrics {
  int frames_scored = 0;            ///< frames with a ground-truth box (absent rows are not scored)
  int frames_absent = 0;            ///< ground-truth rows marking the target absent
  int frames_tracked = 0;           ///< scored frames where the tracker reported a box
  double precision = 0;             ///< fraction of scored frames with centre error <= threshold
  double success = 0;               ///< fraction with IoU > success_iou
  double auc = 0;                   ///< mean success over the thresholds (area under the plot)
  int auc_thresholds = 0;           ///< number of thresholds used for `auc`
  double tracked_fraction = 0;      ///< frames_tracked / frames_scored
  double mean_centre_error_px = 0;  ///< over frames with a reported box (NaN if none)
  std::vector<double> success_curve;  ///< success at each threshold
};

/// Scores `predicted` (nullopt = the tracker reported no box: centre error infinite, IoU 0)
/// against `truth`, frame by frame over the first min(size) frames. Frames where the truth
/// is absent are skipped. The designation frame is scored like any other (OTB convention).
/// @throws std::invalid_argument for a non-positive threshold step or step > 1.
OnePassMetrics evaluateOnePass(const std::vector<std::optional<cv::Rect2d>>& predicted,
                               const std::vector<std::optional<cv::Rect2d>>& truth,
                               const OnePassOptions& options = {});

/// One frame of a tracker's output over a run, for the loss / re-acquisition summary.
struct TrackFrame {
  double stamp_s = 0;  ///< [s] capture time (non-decreasing)
  bool held = false;   ///< the target is held in this frame (what "held" means is the caller's)
};

/// Losses of a target over a run and how long each took to get back.
struct LossSummary {
  int frames = 0;  ///< frames summarised
  int frames_held = 0;
  int losses = 0;  ///< transitions held -> not held (after the first held frame)
  /// [s] per completed loss: stamp of the frame that held the target again minus the stamp of
  /// the first frame without it (the loss still open at the end of the run is not in here).
  std::vector<double> reacquire_s;
  bool lost_at_end = false;  ///< the last loss had not ended when the run ended
  double open_loss_s = 0;    ///< [s] length of that open loss (last stamp - its first frame)
  /// [s] the longest loss, the open one at the end included (0 without losses).
  double longest_loss_s = 0;
};

/// Summarises held / not-held frames into losses. Frames before the target was first held
/// are not a loss (nothing was acquired yet). Frames with a decreasing stamp are skipped.
LossSummary summarizeLosses(const std::vector<TrackFrame>& frames);

/// Distance between box centres [px].
double centreDistance(const cv::Rect2d& a, const cv::Rect2d& b);

}  // namespace cinepilot::vision
