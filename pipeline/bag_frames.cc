// Camera frames to image pairs: pairing, motion, still runs (bag_frames.h).
#include "pipeline/bag_frames.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <sstream>
#include <utility>
#include <vector>

#include <glog/logging.h>
#include <opencv2/imgproc.hpp>

#include "solvers/image_pair_check.h"

namespace mmcal {
namespace {

int64_t AbsDiff(int64_t a, int64_t b) { return a > b ? a - b : b - a; }

}  // namespace

StereoPairer::StereoPairer(int64_t tolerance_ns, size_t max_queue,
                           std::function<void(StereoFrame&&)> on_pair)
    : tolerance_ns_(tolerance_ns),
      max_queue_(std::max<size_t>(max_queue, 2)),
      on_pair_(std::move(on_pair)) {}

void StereoPairer::Push(bool left, CameraFrame&& frame) {
  std::deque<CameraFrame>& q = queue_[left ? 0 : 1];
  q.push_back(std::move(frame));
  if (q.size() > max_queue_) {
    q.pop_front();
    ++unpaired_;
  }
  Match(false);
}

void StereoPairer::Match(bool final_pass) {
  std::deque<CameraFrame>& l = queue_[0];
  std::deque<CameraFrame>& r = queue_[1];
  while (!l.empty() && !r.empty()) {
    const int64_t d = AbsDiff(l.front().time_ns, r.front().time_ns);
    // A later frame of one camera nearer the other's front: the front has
    // no partner.
    if (r.size() > 1 && AbsDiff(l.front().time_ns, r[1].time_ns) <= d) {
      r.pop_front();
      ++unpaired_;
      continue;
    }
    if (l.size() > 1 && AbsDiff(r.front().time_ns, l[1].time_ns) <= d) {
      l.pop_front();
      ++unpaired_;
      continue;
    }
    if (d <= tolerance_ns_) {
      StereoFrame pair;
      pair.left = std::move(l.front());
      pair.right = std::move(r.front());
      l.pop_front();
      r.pop_front();
      ++pairs_;
      on_pair_(std::move(pair));
      continue;
    }
    // Too far apart: the older frame's partner can no longer come.
    (l.front().time_ns < r.front().time_ns ? l : r).pop_front();
    ++unpaired_;
  }
  if (final_pass) {
    unpaired_ += static_cast<int64_t>(l.size() + r.size());
    l.clear();
    r.clear();
  }
}

void StereoPairer::Flush() { Match(true); }

bool StillOptions::Check(std::string* why) const {
  std::ostringstream s;
  if (!(threshold_grey >= 0 && std::isfinite(threshold_grey))) {
    s << "threshold_grey must be >= 0";
  } else if (!(noise_margin >= 0 && std::isfinite(noise_margin))) {
    s << "noise_margin must be >= 0";
  } else if (min_still_frames < 2) {
    s << "min_still_frames must be >= 2";
  } else if (!(max_frame_gap_s > 0 && std::isfinite(max_frame_gap_s))) {
    s << "max_frame_gap_s must be > 0";
  } else if (grid_blocks < 1 || grid_blocks > 256) {
    s << "grid_blocks must be in [1, 256]";
  }
  if (why) *why = s.str();
  return s.str().empty();
}

cv::Mat GreyOf(const cv::Mat& image) {
  if (image.channels() == 1) return image;
  cv::Mat grey;
  cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  return grey;
}

FrameMotion CompareFrames(const cv::Mat& a_grey, double a_sigma,
                          const cv::Mat& b_grey, double b_sigma,
                          const StillOptions& options) {
  CHECK_EQ(a_grey.type(), CV_8UC1);
  CHECK_EQ(b_grey.type(), CV_8UC1);
  CHECK(a_grey.size() == b_grey.size());
  // Sums of |a - b| over a grid of blocks (no image-sized buffer: the
  // import compares two frames a pair).
  const int w = a_grey.cols, h = a_grey.rows;
  const int nx = std::max(1, std::min(options.grid_blocks, w));
  const int ny = std::max(1, std::min(options.grid_blocks, h));
  std::vector<int> block_of_column(w);
  for (int x = 0; x < w; ++x) {
    block_of_column[x] = static_cast<int>(static_cast<int64_t>(x) * nx / w);
  }
  std::vector<int64_t> sums(static_cast<size_t>(nx) * ny, 0);
  std::vector<int64_t> counts(sums.size(), 0);
  for (int y = 0; y < h; ++y) {
    const uint8_t* pa = a_grey.ptr<uint8_t>(y);
    const uint8_t* pb = b_grey.ptr<uint8_t>(y);
    const size_t row = static_cast<size_t>(static_cast<int64_t>(y) * ny / h) *
                       static_cast<size_t>(nx);
    for (int x = 0; x < w; ++x) {
      const size_t k = row + block_of_column[x];
      sums[k] += std::abs(static_cast<int>(pa[x]) - static_cast<int>(pb[x]));
      ++counts[k];
    }
  }
  double max_block = 0.0;
  for (size_t k = 0; k < sums.size(); ++k) {
    if (counts[k] > 0) {
      max_block = std::max(max_block, static_cast<double>(sums[k]) /
                                          static_cast<double>(counts[k]));
    }
  }
  FrameMotion m;
  m.motion_grey = max_block;
  m.threshold_grey = options.noise_margin * std::sqrt(2.0 / M_PI) *
                         std::sqrt(a_sigma * a_sigma + b_sigma * b_sigma) +
                     options.threshold_grey;
  m.still = m.motion_grey <= m.threshold_grey;
  return m;
}

StillPairPicker::StillPairPicker(
    const StillOptions& options,
    std::function<void(const StereoFrame&)> on_still)
    : options_(options), on_still_(std::move(on_still)) {
  std::string why;
  CHECK(options_.Check(&why)) << why;
}

void StillPairPicker::Push(StereoFrame&& pair) {
  ++counts_.pairs_seen;
  Held held;
  held.left_sigma = ImageNoiseSigma(pair.left.image);
  held.right_sigma = ImageNoiseSigma(pair.right.image);
  const int64_t max_gap_ns =
      static_cast<int64_t>(options_.max_frame_gap_s * 1e9);
  bool still = false;
  double motion = 0.0;
  if (previous_ && pair.TimeNs() - previous_->pair.TimeNs() <= max_gap_ns) {
    const FrameMotion left =
        CompareFrames(previous_->pair.left.image, previous_->left_sigma,
                      pair.left.image, held.left_sigma, options_);
    const FrameMotion right =
        CompareFrames(previous_->pair.right.image, previous_->right_sigma,
                      pair.right.image, held.right_sigma, options_);
    still = left.still && right.still;
    motion = std::max(left.motion_grey, right.motion_grey);
  }
  if (!still) {
    EndRun();
  } else if (run_frames_ == 0) {
    run_frames_ = 2;
    best_ = pair;
    best_motion_ = motion;
  } else {
    ++run_frames_;
    if (motion < best_motion_) {
      best_ = pair;
      best_motion_ = motion;
    }
  }
  held.pair = std::move(pair);
  previous_ = std::move(held);
}

void StillPairPicker::EndRun() {
  if (run_frames_ >= options_.min_still_frames) {
    ++counts_.still_runs;
    on_still_(*best_);
  } else if (run_frames_ > 0) {
    ++counts_.short_runs;
  }
  run_frames_ = 0;
  best_.reset();
}

void StillPairPicker::Flush() {
  EndRun();
  previous_.reset();
}

ScenePairPicker::ScenePairPicker(const StillOptions& options,
                                 std::optional<int64_t> at_time_ns)
    : options_(options), at_time_ns_(at_time_ns) {
  std::string why;
  CHECK(options_.Check(&why)) << why;
  best_motion_.motion_grey = std::numeric_limits<double>::infinity();
}

void ScenePairPicker::Push(StereoFrame&& pair) {
  ++pairs_seen_;
  const cv::Mat left = GreyOf(pair.left.image);
  const cv::Mat right = GreyOf(pair.right.image);
  const double sigma[2] = {ImageNoiseSigma(left), ImageNoiseSigma(right)};
  const int64_t max_gap_ns =
      static_cast<int64_t>(options_.max_frame_gap_s * 1e9);
  FrameMotion motion;
  motion.motion_grey = std::numeric_limits<double>::infinity();
  if (!previous_left_.empty() &&
      pair.TimeNs() - previous_time_ns_ <= max_gap_ns &&
      previous_left_.size() == left.size()) {
    const FrameMotion l = CompareFrames(previous_left_, previous_sigma_[0],
                                        left, sigma[0], options_);
    const FrameMotion r = CompareFrames(previous_right_, previous_sigma_[1],
                                        right, sigma[1], options_);
    motion = l.motion_grey >= r.motion_grey ? l : r;
    motion.still = l.still && r.still;
  }
  const double score =
      at_time_ns_ ? static_cast<double>(AbsDiff(pair.TimeNs(), *at_time_ns_))
                  : motion.motion_grey;
  if (!best_ || score < best_score_) {
    best_score_ = score;
    best_motion_ = motion;
    best_ = pair;
  }
  previous_left_ = left;
  previous_right_ = right;
  previous_sigma_[0] = sigma[0];
  previous_sigma_[1] = sigma[1];
  previous_time_ns_ = pair.TimeNs();
}

}  // namespace mmcal
