// Camera frames of a bag to the dataset's image pairs, for `mmcal import`
// (pipeline/bag_import.h; docs/bags.md, "Importing a capture"), streaming:
// frames come one at a time in the bag's order and only a few are held.
//
// - StereoPairer pairs each left frame with the right frame whose time is
//   nearest, when they are at most `tolerance` apart; the others are counted
//   as unpaired.
// - Motion between two frames (CompareFrames): the largest mean |a - b| over
//   a grid of blocks (grey levels), so that a board moving in one part of
//   the image is not averaged away by a still background. Two exposures of
//   a still view differ by noise alone: per pixel N(0, sigma_a^2 +
//   sigma_b^2), whose mean absolute value is sqrt(2 / pi) * sqrt(sigma_a^2 +
//   sigma_b^2), each sigma estimated from its image (ImageNoiseSigma,
//   solvers/image_pair_check.h). A frame is still after the previous one
//   when the motion is at most noise_margin times that plus
//   threshold_grey.
// - StillPairPicker (the board phase): a run of consecutive stereo pairs,
//   each still after the one before in both cameras, of at least
//   min_still_frames frames is one board pose held still; its stillest pair
//   (the least motion from its predecessor) is emitted when the run ends.
// - ScenePairPicker (the scene): the pair nearest a given time, or else the
//   stillest pair of the scene window.
//
// Frames are 8-bit: grey for the board phase, BGR for the scene (the motion
// is measured on grey). Times in nanoseconds on the cameras' clock.
#pragma once

#include <cstdint>
#include <deque>
#include <functional>
#include <limits>
#include <optional>
#include <string>

#include <opencv2/core.hpp>

namespace mmcal {

// One decoded camera frame.
struct CameraFrame {
  int64_t time_ns = 0;
  int message_index = 0;  // within its topic
  cv::Mat image;          // 8-bit grey or BGR
};

// A left and a right frame taken together.
struct StereoFrame {
  CameraFrame left, right;
  int64_t TimeNs() const { return left.time_ns; }
};

class StereoPairer {
 public:
  // `tolerance_ns`: the largest |left time - right time| of a pair (keep it
  // under half the frame period); `max_queue`: frames a camera may hold
  // waiting for the other's, beyond which its oldest is dropped.
  StereoPairer(int64_t tolerance_ns, size_t max_queue,
               std::function<void(StereoFrame&&)> on_pair);
  void Push(bool left, CameraFrame&& frame);
  // Pairs what can be paired; the rest is counted unpaired.
  void Flush();
  int64_t unpaired() const { return unpaired_; }
  int64_t pairs() const { return pairs_; }

 private:
  void Match(bool final_pass);
  int64_t tolerance_ns_;
  size_t max_queue_;
  std::function<void(StereoFrame&&)> on_pair_;
  std::deque<CameraFrame> queue_[2];  // [0] left, [1] right
  int64_t unpaired_ = 0, pairs_ = 0;
};

struct StillOptions {
  // Motion allowed beyond what noise gives, grey levels (a block's mean
  // |difference|).
  double threshold_grey = 1.0;
  // Times the noise-only mean |difference| allowed.
  double noise_margin = 2.0;
  // Frames (pairs) a still run needs to count as a held board pose.
  int min_still_frames = 3;
  // Frames further apart than this are not neighbours (the run ends).
  double max_frame_gap_s = 0.5;
  // Blocks a side over which the motion is measured.
  int grid_blocks = 16;
  bool Check(std::string* why) const;
};

struct FrameMotion {
  double motion_grey = 0.0;     // the largest block mean |a - b|
  double threshold_grey = 0.0;  // what noise allows (see above)
  bool still = false;           // motion_grey <= threshold_grey
};

// The motion between two 8-bit grey images of one size, with their noise
// sigmas (ImageNoiseSigma) given.
FrameMotion CompareFrames(const cv::Mat& a_grey, double a_sigma,
                          const cv::Mat& b_grey, double b_sigma,
                          const StillOptions& options);

// The grey image of an 8-bit grey or BGR frame (shared when already grey).
cv::Mat GreyOf(const cv::Mat& image);

struct StillPickCounts {
  int64_t pairs_seen = 0;
  int64_t still_runs = 0;  // runs long enough: board poses emitted
  int64_t short_runs = 0;  // still runs under min_still_frames
};

class StillPairPicker {
 public:
  StillPairPicker(const StillOptions& options,
                  std::function<void(const StereoFrame&)> on_still);
  // Pairs in time order (grey).
  void Push(StereoFrame&& pair);
  // Ends the current run (at the end of the window or of the bags).
  void Flush();
  const StillPickCounts& counts() const { return counts_; }

 private:
  struct Held {
    StereoFrame pair;
    double left_sigma = 0.0, right_sigma = 0.0;
  };
  void EndRun();
  StillOptions options_;
  std::function<void(const StereoFrame&)> on_still_;
  std::optional<Held> previous_;
  std::optional<StereoFrame> best_;
  double best_motion_ = 0.0;
  int run_frames_ = 0;  // frames of the current still run (0: none)
  StillPickCounts counts_;
};

class ScenePairPicker {
 public:
  // With `at_time_ns`, the pair nearest that time; else the stillest.
  ScenePairPicker(const StillOptions& options,
                  std::optional<int64_t> at_time_ns);
  // Pairs in time order (BGR or grey).
  void Push(StereoFrame&& pair);
  bool has_pair() const { return best_.has_value(); }
  const StereoFrame& pair() const { return *best_; }
  // Motion of the chosen pair from the pair before it (infinite for the
  // first pair of the window) and whether that was still.
  const FrameMotion& motion() const { return best_motion_; }
  int64_t pairs_seen() const { return pairs_seen_; }

 private:
  StillOptions options_;
  std::optional<int64_t> at_time_ns_;
  std::optional<StereoFrame> best_;
  FrameMotion best_motion_;
  double best_score_ = std::numeric_limits<double>::infinity();
  cv::Mat previous_left_, previous_right_;  // grey
  double previous_sigma_[2] = {0.0, 0.0};
  int64_t previous_time_ns_ = 0;
  int64_t pairs_seen_ = 0;
};

}  // namespace mmcal
