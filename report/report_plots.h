// The report's plots (report/run_report.h), each one standalone SVG
// document with a title and axis labels that carry units: histograms with
// a fitted normal, grouped bars, a correlation heatmap, and three drawings
// over a camera's image (residual vectors, coverage, a scalar map with its
// colour bar). Axes come from calib/io/svg_plot.h where they are numeric;
// the image drawings keep the image's own orientation (v downwards).
// Deterministic: the same data give the same bytes.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

namespace mmcal {

// A histogram of `values` (NaN skipped) in `num_bins` bins over their
// range, counts on y; with fit_normal the normal of the values' mean and
// standard deviation, scaled to the counts, drawn over it and named in the
// legend with its mean and sigma.
std::string HistogramSvg(const std::string& title, const std::string& x_label,
                         const std::vector<double>& values, int num_bins,
                         bool fit_normal);

// Histograms already binned: `counts` per series over bins of `bin_width`
// from `lo`, drawn as outlined steps (one colour a series).
struct BinnedSeries {
  std::string label;
  std::vector<int> counts;
};
std::string BinnedHistogramSvg(const std::string& title,
                               const std::string& x_label, double lo,
                               double bin_width,
                               const std::vector<BinnedSeries>& series);

// Grouped bars: one group per category (named along x under `x_label`,
// the categories' kind: "board view", "ball"), one bar per series in it.
struct BarSeries {
  std::string label;
  std::vector<double> values;  // one per category; NaN: no bar
};
std::string BarsSvg(const std::string& title, const std::string& x_label,
                    const std::string& y_label,
                    const std::vector<std::string>& categories,
                    const std::vector<BarSeries>& series);

// An n x n correlation matrix as coloured cells (-1 blue, 0 white, +1 red)
// with the parameter names along both sides and a colour bar.
std::string CorrelationHeatmapSvg(const std::string& title,
                                  const std::vector<std::string>& names,
                                  const Eigen::MatrixXd& correlation);

// An image of width x height px as a frame with u (px) and v (px) ticks,
// v growing downwards like the image's rows.
struct ImagePoint {
  Eigen::Vector2d px;
  Eigen::Vector2d vector_px = Eigen::Vector2d::Zero();  // for the arrows
  bool rejected = false;
};

// Each point's residual vector, drawn `scale` times its length (said in
// the title's note), rejected points in red.
std::string VectorsOverImageSvg(const std::string& title, int width, int height,
                                const std::vector<ImagePoint>& points,
                                double scale);

// Where points were seen: a dot per point, rejected ones as red crosses.
std::string CoverageSvg(const std::string& title, int width, int height,
                        const std::vector<ImagePoint>& points);

// A scalar over the image on a regular grid of cells (values row-major,
// rows top to bottom; NaN cells left white), with a colour bar labelled
// in `unit`.
std::string ScalarMapSvg(const std::string& title, int width, int height,
                         int cells_u, int cells_v,
                         const std::vector<double>& values,
                         const std::string& unit);

}  // namespace mmcal
