// The Monte Carlo summary (pipeline/monte_carlo.h) on run files of known
// statistics: Gaussian errors drawn with a fixed seed, reported sigmas
// honest for one block and half the truth for another.
#include "pipeline/monte_carlo.h"

#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "calib/core/chi_square.h"
#include "calib/core/input_error.h"

namespace mmcal {
namespace {

constexpr int kRuns = 400;
constexpr double kTrueSigma[2] = {0.002, 0.5};  // rad, px

std::string Row(uint64_t seed, const std::string& metric, double v,
                const std::string& unit) {
  char b[64];
  std::snprintf(b, sizeof(b), "%.17g", v);
  return "scene,lab," + std::to_string(seed) + "," + metric + "," + b + "," +
         unit + "\n";
}

// Run files of blocks "honest" (reported sigma = true sigma) and
// "optimistic" (reported half of it), 2 coordinates each.
std::vector<MonteCarloRunFile> MakeRuns() {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::vector<MonteCarloRunFile> runs;
  for (int i = 0; i < kRuns; ++i) {
    MonteCarloRunFile f;
    f.seed = 100 + i;
    f.path = "runs/seed_" + std::to_string(f.seed) + ".csv";
    f.csv = Row(f.seed, "run.ok", 1, "");
    for (const auto& [block, reported] :
         {std::pair<std::string, double>{"honest", 1.0}, {"optimistic", 0.5}}) {
      double nees = 0;
      std::string rows;
      for (int k = 0; k < 2; ++k) {
        const char* name = k ? "b" : "a";
        const char* unit = k ? "px" : "rad";
        const double e = kTrueSigma[k] * normal(rng);
        const double s = reported * kTrueSigma[k];
        nees += (e / s) * (e / s);
        rows += Row(f.seed, block + "." + name + ".error", e, unit);
        rows += Row(f.seed, block + "." + name + ".sigma", s, unit);
      }
      f.csv += Row(f.seed, block + ".dof", 2, "") +
               Row(f.seed, block + ".nees", nees, "") + rows;
    }
    runs.push_back(f);
  }
  return runs;
}

TEST(MonteCarloSummary, HonestBlockInBandOptimisticOutside) {
  const MonteCarloSummary s = SummariseMonteCarloRuns(MakeRuns(), kRuns);
  EXPECT_EQ(s.present, kRuns);
  EXPECT_EQ(s.failed, 0);
  ASSERT_EQ(s.blocks.size(), 2u);
  const auto [lo, hi] = MeanNeesBand95(kRuns, 2);
  const BlockSummary& honest = s.blocks[0];
  EXPECT_EQ(honest.block, "honest");
  EXPECT_EQ(honest.dof, 2);
  EXPECT_EQ(honest.runs, kRuns);
  EXPECT_DOUBLE_EQ(honest.band_low, lo);
  EXPECT_DOUBLE_EQ(honest.band_high, hi);
  EXPECT_TRUE(honest.InBand()) << honest.mean_nees;
  // Reported sigma half the truth: NEES 4x, far outside.
  const BlockSummary& optimistic = s.blocks[1];
  EXPECT_FALSE(optimistic.InBand());
  EXPECT_NEAR(optimistic.mean_nees, 4 * 2, 4 * (hi - 2));
  for (const BlockSummary* b : {&honest, &optimistic}) {
    ASSERT_EQ(b->coordinates.size(), 2u);
    for (int k = 0; k < 2; ++k) {
      const CoordinateSummary& c = b->coordinates[k];
      EXPECT_EQ(c.name, k ? "b" : "a");
      EXPECT_EQ(c.unit, k ? "px" : "rad");
      EXPECT_EQ(c.runs, kRuns);
      // Zero-mean draws: the bias within 3 standard errors; the sample
      // sigma of 400 draws within 10 % of the truth (its s.e. is 3.5 %).
      EXPECT_LT(std::abs(c.bias), 3 * c.bias_standard_error);
      EXPECT_NEAR(c.bias_standard_error, c.empirical_sigma / std::sqrt(kRuns),
                  1e-15);
      EXPECT_NEAR(c.empirical_sigma, kTrueSigma[k], 0.10 * kTrueSigma[k]);
      EXPECT_NEAR(c.predicted_sigma, (b == &honest ? 1.0 : 0.5) * kTrueSigma[k],
                  1e-15);
    }
  }
  const std::string table = FormatMonteCarloSummary(s);
  EXPECT_NE(table.find("in band"), std::string::npos) << table;
  EXPECT_NE(table.find("OUTSIDE"), std::string::npos) << table;
  EXPECT_NE(table.find("deg"), std::string::npos) << table;  // rad printed
}

TEST(MonteCarloSummary, FailedRunCountedWithItsReason) {
  std::vector<MonteCarloRunFile> runs = MakeRuns();
  runs.resize(3);
  runs[1].csv = Row(runs[1].seed, "run.ok", 0, "");
  runs[1].failure = "extrinsic: found 2 balls in the lidar cloud\n";
  const MonteCarloSummary s = SummariseMonteCarloRuns(runs, 5);
  EXPECT_EQ(s.requested, 5);
  EXPECT_EQ(s.present, 3);
  EXPECT_EQ(s.failed, 1);
  ASSERT_EQ(s.failures.size(), 1u);
  EXPECT_EQ(s.failures[0],
            "seed 101: extrinsic: found 2 balls in the lidar cloud");
  ASSERT_EQ(s.blocks.size(), 2u);
  EXPECT_EQ(s.blocks[0].runs, 2);  // the failed run has no block
}

// products.* rows: each metric's mean and the standard error of the mean,
// the .ok flags left out, a run without the rows not counted.
TEST(MonteCarloSummary, ProductsMeanAndStandardError) {
  constexpr double kExact = 1e-15;  // relative: a sum of four
  std::vector<MonteCarloRunFile> runs = MakeRuns();
  runs.resize(5);
  const double rmse_m[4] = {0.010, 0.012, 0.011, 0.013};
  for (int i = 0; i < 4; ++i) {
    runs[i].csv +=
        Row(runs[i].seed, "products.without_offset_model.ok", 1, "") +
        Row(runs[i].seed, "products.without_offset_model.cloud_rmse", rmse_m[i],
            "m");
  }
  const MonteCarloSummary s = SummariseMonteCarloRuns(runs, 5);
  ASSERT_EQ(s.products.size(), 1u);
  const ProductSummary& p = s.products[0];
  EXPECT_EQ(p.metric, "products.without_offset_model.cloud_rmse");
  EXPECT_EQ(p.unit, "m");
  EXPECT_EQ(p.runs, 4);
  EXPECT_NEAR(p.mean, 0.0115, kExact * 0.0115);
  // Sample sigma of {10, 12, 11, 13} mm: sqrt(5/3) mm; over sqrt(4).
  const double se = std::sqrt(5.0 / 3.0) * 1e-3 / 2.0;
  EXPECT_NEAR(p.standard_error, se, 1e-12 * se);
  EXPECT_TRUE(SummariseMonteCarloRuns(MakeRuns(), kRuns).products.empty());
}

TEST(MonteCarloSummary, MalformedRowNamesTheFileAndLine) {
  std::vector<MonteCarloRunFile> runs = MakeRuns();
  runs.resize(1);
  runs[0].csv += "scene,lab,100,honest.nees\n";  // line 14: 1 + 2 x 6 before
  try {
    SummariseMonteCarloRuns(runs, 1);
    FAIL() << "no InputError";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("runs/seed_100.csv"), std::string::npos) << what;
    EXPECT_NE(what.find("line 14"), std::string::npos) << what;
    EXPECT_NE(what.find("6 comma-separated fields"), std::string::npos) << what;
  }
}

}  // namespace
}  // namespace mmcal
