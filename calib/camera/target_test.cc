// TargetSpec geometry (hand-checked corner positions, Kalibr's layout) and
// the target YAML reader's acceptance and error messages.
#include "calib/camera/target.h"

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "calib/core/input_error.h"

namespace mmcal {
namespace {

using ::testing::HasSubstr;

constexpr double kTol = 1e-12;

void ExpectPoint(const std::vector<Eigen::Vector3d>& points, int id, double x,
                 double y) {
  SCOPED_TRACE("corner " + std::to_string(id));
  ASSERT_LT(id, static_cast<int>(points.size()));
  EXPECT_NEAR(points[id].x(), x, kTol);
  EXPECT_NEAR(points[id].y(), y, kTol);
  EXPECT_EQ(points[id].z(), 0.0);
}

TEST(TargetSpec, ChessboardCorners) {
  // 3 rows x 4 cols of inner corners, 5 cm squares.
  const TargetSpec t = TargetSpec::Chessboard(3, 4, 0.05);
  EXPECT_EQ(t.NumCorners(), 12);
  EXPECT_EQ(t.NumTags(), 0);
  const auto p = t.CornerPointsInBoard();
  ASSERT_EQ(p.size(), 12u);
  ExpectPoint(p, 0, 0.0, 0.0);
  ExpectPoint(p, 1, 0.05, 0.0);   // along the row: x
  ExpectPoint(p, 3, 0.15, 0.0);   // last of row 0
  ExpectPoint(p, 4, 0.0, 0.05);   // row 1, col 0: y
  ExpectPoint(p, 6, 0.10, 0.05);  // row 1, col 2
  ExpectPoint(p, 11, 0.15, 0.10);
}

TEST(TargetSpec, AprilGridCorners) {
  // 2 rows x 3 cols of 10 cm tags, gap 0.25 * 10 cm = 2.5 cm: pitch 12.5 cm.
  const TargetSpec t = TargetSpec::AprilGrid(2, 3, 0.1, 0.25);
  EXPECT_EQ(t.NumTags(), 6);
  EXPECT_EQ(t.NumCorners(), 24);
  const auto p = t.CornerPointsInBoard();
  ASSERT_EQ(p.size(), 24u);
  // Tag 0 at the origin, corners bottom-left, bottom-right, top-right,
  // top-left (board y up).
  ExpectPoint(p, 0, 0.0, 0.0);
  ExpectPoint(p, 1, 0.1, 0.0);
  ExpectPoint(p, 2, 0.1, 0.1);
  ExpectPoint(p, 3, 0.0, 0.1);
  // Tag 1: row 0, col 1.
  ExpectPoint(p, 4, 0.125, 0.0);
  ExpectPoint(p, 5, 0.225, 0.0);
  ExpectPoint(p, 6, 0.225, 0.1);
  ExpectPoint(p, 7, 0.125, 0.1);
  // Tag 3: row 1, col 0.
  ExpectPoint(p, 12, 0.0, 0.125);
  ExpectPoint(p, 14, 0.1, 0.225);
  // Tag 5: row 1, col 2, corner k = 2.
  ExpectPoint(p, 22, 0.35, 0.225);
}

// Our ids against Kalibr's point index (target.h): Kalibr lays the corners
// out on a (2 rows) x (2 cols) grid, grid column c at
// x = floor(c / 2) * pitch + (c % 2) * s, likewise y for grid row r.
TEST(TargetSpec, AprilGridMatchesKalibrPointIndex) {
  const TargetSpec t = TargetSpec::AprilGrid(3, 4, 0.088, 0.3);
  const double s = t.tag_size_m, pitch = s * (1.0 + t.tag_spacing);
  const auto p = t.CornerPointsInBoard();
  const int grid_cols = 2 * t.cols;
  for (int tag = 0; tag < t.NumTags(); ++tag) {
    const int row = tag / t.cols, col = tag % t.cols;
    for (int k = 0; k < 4; ++k) {
      const int kalibr =
          (2 * row + (k >= 2)) * grid_cols + 2 * col + (k == 1 || k == 2);
      const int r = kalibr / grid_cols, c = kalibr % grid_cols;
      const double x = (c / 2) * pitch + (c % 2) * s;
      const double y = (r / 2) * pitch + (r % 2) * s;
      ExpectPoint(p, 4 * tag + k, x, y);
    }
  }
}

TEST(TargetSpec, Check) {
  std::string why;
  EXPECT_TRUE(TargetSpec::Chessboard(6, 9, 0.04).Check(&why)) << why;
  EXPECT_TRUE(why.empty());
  EXPECT_TRUE(TargetSpec::AprilGrid(6, 6, 0.088, 0.3).Check(nullptr));

  EXPECT_FALSE(TargetSpec::Chessboard(1, 9, 0.04).Check(&why));
  EXPECT_THAT(why, HasSubstr("rows"));
  EXPECT_FALSE(TargetSpec::Chessboard(6, 9, 0.0).Check(&why));
  EXPECT_THAT(why, HasSubstr("square_size_m"));
  EXPECT_FALSE(TargetSpec::Chessboard(6, 9, 40.0).Check(&why));  // millimetres?
  EXPECT_THAT(why, HasSubstr("square_size_m"));
  EXPECT_FALSE(TargetSpec::AprilGrid(6, 6, -0.088, 0.3).Check(&why));
  EXPECT_THAT(why, HasSubstr("tag_size_m"));
  EXPECT_FALSE(TargetSpec::AprilGrid(6, 6, 0.088, 0.0).Check(&why));
  EXPECT_THAT(why, HasSubstr("tag_spacing"));
  EXPECT_FALSE(
      TargetSpec::AprilGrid(30, 30, 0.01, 0.3).Check(&why));  // > 587 tags
  EXPECT_THAT(why, HasSubstr("587"));
  TargetSpec family = TargetSpec::AprilGrid(6, 6, 0.088, 0.3);
  family.tag_family = "tag25h9";
  EXPECT_FALSE(family.Check(&why));
  EXPECT_THAT(why, HasSubstr("tag_family"));
}

// Writes files under a fresh temporary directory, removed afterwards.
class TargetFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = std::filesystem::temp_directory_path() /
           ("mmcal_target_test_" + std::to_string(::getpid()) + "_" +
            info->name());
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  std::string Write(const std::string& name, const std::string& text) {
    const std::string path = (dir_ / name).string();
    std::ofstream(path) << text;
    return path;
  }

  // The message of the InputError LoadTargetSpec throws for `text`; checks
  // that it names the file and `field`.
  std::string ErrorFor(const std::string& text, const std::string& field) {
    const std::string path = Write("bad.yaml", text);
    try {
      LoadTargetSpec(path);
    } catch (const InputError& e) {
      const std::string message = e.what();
      EXPECT_THAT(message, HasSubstr(path));
      EXPECT_THAT(message, HasSubstr("'" + field + "'"));
      return message;
    }
    ADD_FAILURE() << "no InputError for:\n" << text;
    return "";
  }

  std::filesystem::path dir_;
};

TEST_F(TargetFileTest, LoadsChessboard) {
  const std::string path = Write("chess.yaml",
                                 "type: chessboard\n"
                                 "rows: 6\n"
                                 "cols: 9\n"
                                 "square_size_m: 0.04\n");
  const TargetSpec t = LoadTargetSpec(path);
  EXPECT_EQ(t.type, TargetType::kChessboard);
  EXPECT_EQ(t.rows, 6);
  EXPECT_EQ(t.cols, 9);
  EXPECT_DOUBLE_EQ(t.square_size_m, 0.04);
  EXPECT_EQ(t.scale_sigma, 0.002);  // the default: an unmeasured print
  const TargetSpec measured = LoadTargetSpec(
      Write("measured.yaml",
            "type: chessboard\nrows: 6\ncols: 9\nsquare_size_m: 0.04\n"
            "scale_sigma: 0.0005\n"));
  EXPECT_EQ(measured.scale_sigma, 0.0005);
}

TEST_F(TargetFileTest, LoadsAprilGrid) {
  const std::string path = Write("grid.yaml",
                                 "# Kalibr's 6x6 grid\n"
                                 "type: aprilgrid\n"
                                 "rows: 6\n"
                                 "cols: 6\n"
                                 "tag_size_m: 0.088\n"
                                 "tag_spacing: 0.3\n"
                                 "tag_family: tag36h11\n");
  const TargetSpec t = LoadTargetSpec(path);
  EXPECT_EQ(t.type, TargetType::kAprilGrid);
  EXPECT_EQ(t.rows, 6);
  EXPECT_EQ(t.cols, 6);
  EXPECT_DOUBLE_EQ(t.tag_size_m, 0.088);
  EXPECT_DOUBLE_EQ(t.tag_spacing, 0.3);
  EXPECT_EQ(t.tag_family, "tag36h11");
  // tag_family may be left out; fields of the other type are ignored.
  const TargetSpec u = LoadTargetSpec(Write("grid2.yaml",
                                            "type: aprilgrid\n"
                                            "rows: 2\n"
                                            "cols: 3\n"
                                            "square_size_m: 0.04\n"
                                            "tag_size_m: 0.05\n"
                                            "tag_spacing: 0.25\n"));
  EXPECT_EQ(u.tag_family, "tag36h11");
  EXPECT_EQ(u.NumCorners(), 24);
}

TEST_F(TargetFileTest, ShippedConfigsLoad) {
  const std::filesystem::path configs =
      std::filesystem::path(MMCAL_SOURCE_DIR) / "configs" / "targets";
  const TargetSpec chess =
      LoadTargetSpec((configs / "chessboard_9x6_40mm.yaml").string());
  EXPECT_EQ(chess.type, TargetType::kChessboard);
  EXPECT_EQ(chess.rows, 6);
  EXPECT_EQ(chess.cols, 9);
  EXPECT_DOUBLE_EQ(chess.square_size_m, 0.04);
  const TargetSpec grid =
      LoadTargetSpec((configs / "aprilgrid_6x6.yaml").string());
  EXPECT_EQ(grid.type, TargetType::kAprilGrid);
  EXPECT_EQ(grid.NumTags(), 36);
  EXPECT_DOUBLE_EQ(grid.tag_size_m, 0.088);
  EXPECT_DOUBLE_EQ(grid.tag_spacing, 0.3);
}

TEST_F(TargetFileTest, SaveThenLoadRoundTrips) {
  for (const TargetSpec& t : {TargetSpec::Chessboard(7, 10, 0.0254),
                              TargetSpec::AprilGrid(5, 4, 0.0312, 0.3)}) {
    const std::string path = (dir_ / "saved.yaml").string();
    SaveTargetSpec(t, path);
    const TargetSpec u = LoadTargetSpec(path);
    EXPECT_EQ(u.type, t.type);
    EXPECT_EQ(u.rows, t.rows);
    EXPECT_EQ(u.cols, t.cols);
    EXPECT_EQ(u.square_size_m, t.square_size_m);
    EXPECT_EQ(u.tag_size_m, t.tag_size_m);
    EXPECT_EQ(u.tag_spacing, t.tag_spacing);
    EXPECT_EQ(u.tag_family, t.tag_family);
    EXPECT_EQ(u.scale_sigma, t.scale_sigma);
  }
}

TEST_F(TargetFileTest, MissingFileNamesTheFile) {
  const std::string path = (dir_ / "nope.yaml").string();
  try {
    LoadTargetSpec(path);
    ADD_FAILURE() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_THAT(std::string(e.what()), HasSubstr(path));
  }
}

TEST_F(TargetFileTest, MissingField) {
  const std::string m =
      ErrorFor("type: chessboard\ncols: 9\nsquare_size_m: 0.04\n", "rows");
  EXPECT_THAT(m, HasSubstr("expected an integer number of inner corners"));
  EXPECT_THAT(m, HasSubstr("missing"));
  ErrorFor("type: aprilgrid\nrows: 6\ncols: 6\ntag_size_m: 0.088\n",
           "tag_spacing");
  ErrorFor("type: chessboard\nrows: 6\ncols: 9\n", "square_size_m");
  ErrorFor("rows: 6\ncols: 9\nsquare_size_m: 0.04\n", "type");
}

TEST_F(TargetFileTest, WrongType) {
  const std::string m = ErrorFor(
      "type: chessboard\nrows: \"six\"\ncols: 9\nsquare_size_m: 0.04\n",
      "rows");
  EXPECT_THAT(m, HasSubstr("expected an integer"));
  EXPECT_THAT(m, HasSubstr("six"));
  EXPECT_THAT(m, HasSubstr("line 2"));
  ErrorFor("type: chessboard\nrows: 6.5\ncols: 9\nsquare_size_m: 0.04\n",
           "rows");
  ErrorFor("type: chessboard\nrows: 6\ncols: 9\nsquare_size_m: [0.04]\n",
           "square_size_m");
  ErrorFor("type: chessboard\nrows: 6\ncols: 9\nsquare_size_m: forty\n",
           "square_size_m");
}

TEST_F(TargetFileTest, OutOfRange) {
  const std::string m =
      ErrorFor("type: chessboard\nrows: 6\ncols: 9\nsquare_size_m: -0.04\n",
               "square_size_m");
  EXPECT_THAT(m, HasSubstr("expected a positive edge length in metres"));
  EXPECT_THAT(m, HasSubstr("-0.04"));
  ErrorFor("type: chessboard\nrows: 1\ncols: 9\nsquare_size_m: 0.04\n", "rows");
  for (const char* bad : {"-0.001", "0.06", "huge"}) {
    ErrorFor(std::string("type: chessboard\nrows: 6\ncols: 9\n"
                         "square_size_m: 0.04\nscale_sigma: ") +
                 bad + "\n",
             "scale_sigma");
  }
  ErrorFor("type: chessboard\nrows: 6\ncols: 9\nsquare_size_m: 40\n",
           "square_size_m");
  ErrorFor(
      "type: aprilgrid\nrows: 6\ncols: 6\ntag_size_m: 0\n"
      "tag_spacing: 0.3\n",
      "tag_size_m");
  ErrorFor(
      "type: aprilgrid\nrows: 6\ncols: 6\ntag_size_m: 0.088\n"
      "tag_spacing: -1\n",
      "tag_spacing");
  ErrorFor(
      "type: aprilgrid\nrows: 30\ncols: 30\ntag_size_m: 0.01\n"
      "tag_spacing: 0.3\n",
      "rows");
}

TEST_F(TargetFileTest, UnknownTypeFamilyOrField) {
  const std::string m = ErrorFor(
      "type: circles\nrows: 6\ncols: 9\nsquare_size_m: 0.04\n", "type");
  EXPECT_THAT(m, HasSubstr("expected chessboard or aprilgrid"));
  EXPECT_THAT(m, HasSubstr("circles"));
  ErrorFor(
      "type: aprilgrid\nrows: 6\ncols: 6\ntag_size_m: 0.088\n"
      "tag_spacing: 0.3\ntag_family: tag25h9\n",
      "tag_family");
  // A misspelt field is reported rather than silently ignored.
  ErrorFor("type: chessboard\nrows: 6\ncols: 9\nsquare_size: 0.04\n",
           "square_size");
}

TEST_F(TargetFileTest, NotAMapOrNotYaml) {
  ErrorFor("- 6\n- 9\n", "<document>");
  const std::string path = Write("broken.yaml", "type: [chessboard\nrows: 6\n");
  try {
    LoadTargetSpec(path);
    ADD_FAILURE() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_THAT(std::string(e.what()), HasSubstr(path));
    EXPECT_THAT(std::string(e.what()), HasSubstr("not valid YAML"));
  }
}

}  // namespace
}  // namespace mmcal
