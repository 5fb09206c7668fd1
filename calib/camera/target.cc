#include "calib/camera/target.h"

#include <algorithm>
#include <cmath>
#include <optional>
#include <sstream>

#include <glog/logging.h>
#include <yaml-cpp/yaml.h>

#include "calib/core/atomic_file.h"
#include "calib/core/input_error.h"
#include "calib/core/text.h"
#include "calib/io/yaml_util.h"

namespace mmcal {
namespace {

constexpr const char* kTag36h11 = "tag36h11";
// tag36h11 has 587 codes, so a grid can hold at most that many tags.
constexpr int kTag36h11NumCodes = 587;
// Board dimensions above this are typos, not boards.
constexpr int kMaxRowsOrCols = 1000;
// A square or tag edge above this many metres is almost certainly a size
// given in millimetres or centimetres.
constexpr double kMaxEdgeM = 5.0;
// Largest accepted gap-to-tag ratio.
constexpr double kMaxTagSpacing = 10.0;

std::string ExpectedCount(TargetType type) {
  return type == TargetType::kChessboard
             ? "an integer number of inner corners in [2, " +
                   std::to_string(kMaxRowsOrCols) + "]"
             : "an integer number of tags in [2, " +
                   std::to_string(kMaxRowsOrCols) + "]";
}

std::string ExpectedEdge() {
  std::ostringstream s;
  s << "a positive edge length in metres (at most " << kMaxEdgeM << ")";
  return s.str();
}

std::string ExpectedSpacing() {
  std::ostringstream s;
  s << "a ratio gap / tag_size in (0, " << kMaxTagSpacing << "]";
  return s.str();
}

bool IsEdgeOk(double v) {
  return std::isfinite(v) && v > 0.0 && v <= kMaxEdgeM;
}

bool IsSpacingOk(double v) {
  return std::isfinite(v) && v > 0.0 && v <= kMaxTagSpacing;
}

constexpr const char* kTag36h11Expected =
    "tag36h11 (the only family supported)";

struct FieldProblem {
  std::string field;
  std::string expected;
  std::string got;
};

// The first field of `t` that is out of range, in file order.
std::optional<FieldProblem> FindProblem(const TargetSpec& t) {
  const auto count_ok = [](int n) { return n >= 2 && n <= kMaxRowsOrCols; };
  if (t.type != TargetType::kChessboard && t.type != TargetType::kAprilGrid) {
    return FieldProblem{"type", "chessboard or aprilgrid",
                        StreamText(static_cast<int>(t.type))};
  }
  if (!count_ok(t.rows)) {
    return FieldProblem{"rows", ExpectedCount(t.type), StreamText(t.rows)};
  }
  if (!count_ok(t.cols)) {
    return FieldProblem{"cols", ExpectedCount(t.type), StreamText(t.cols)};
  }
  if (t.type == TargetType::kChessboard) {
    if (!IsEdgeOk(t.square_size_m)) {
      return FieldProblem{"square_size_m", ExpectedEdge(),
                          StreamText(t.square_size_m)};
    }
    return std::nullopt;
  }
  if (!IsEdgeOk(t.tag_size_m)) {
    return FieldProblem{"tag_size_m", ExpectedEdge(), StreamText(t.tag_size_m)};
  }
  if (!IsSpacingOk(t.tag_spacing)) {
    return FieldProblem{"tag_spacing", ExpectedSpacing(),
                        StreamText(t.tag_spacing)};
  }
  if (t.tag_family != kTag36h11) {
    return FieldProblem{"tag_family", kTag36h11Expected,
                        "'" + t.tag_family + "'"};
  }
  if (t.rows * t.cols > kTag36h11NumCodes) {
    return FieldProblem{
        "rows",
        "rows * cols <= " + StreamText(kTag36h11NumCodes) + " (tag36h11 codes)",
        StreamText(t.rows) + " * " + StreamText(t.cols)};
  }
  return std::nullopt;
}

}  // namespace

const char* TargetTypeName(TargetType type) {
  switch (type) {
    case TargetType::kChessboard:
      return "chessboard";
    case TargetType::kAprilGrid:
      return "aprilgrid";
  }
  return "unknown";
}

int TargetSpec::NumTags() const {
  return type == TargetType::kAprilGrid ? rows * cols : 0;
}

int TargetSpec::NumCorners() const {
  return type == TargetType::kChessboard ? rows * cols : 4 * rows * cols;
}

std::vector<Eigen::Vector3d> TargetSpec::CornerPointsInBoard() const {
  std::vector<Eigen::Vector3d> points;
  points.reserve(static_cast<size_t>(std::max(NumCorners(), 0)));
  if (type == TargetType::kChessboard) {
    for (int row = 0; row < rows; ++row) {
      for (int col = 0; col < cols; ++col) {
        points.emplace_back(col * square_size_m, row * square_size_m, 0.0);
      }
    }
    return points;
  }
  const double s = tag_size_m;
  const double pitch = s * (1.0 + tag_spacing);
  // Kalibr's within-tag order: (0,0), (s,0), (s,s), (0,s) from the tag's
  // origin corner; bottom-left, bottom-right, top-right, top-left on paper.
  const double kDx[4] = {0.0, 1.0, 1.0, 0.0};
  const double kDy[4] = {0.0, 0.0, 1.0, 1.0};
  for (int row = 0; row < rows; ++row) {
    for (int col = 0; col < cols; ++col) {
      for (int k = 0; k < 4; ++k) {
        points.emplace_back(col * pitch + kDx[k] * s, row * pitch + kDy[k] * s,
                            0.0);
      }
    }
  }
  return points;
}

BoardWarpShape::BoardWarpShape(
    const std::vector<Eigen::Vector3d>& corners_in_board) {
  CHECK(!corners_in_board.empty());
  Eigen::Vector2d lo = corners_in_board[0].head<2>(), hi = lo;
  for (const Eigen::Vector3d& p : corners_in_board) {
    lo = lo.cwiseMin(p.head<2>());
    hi = hi.cwiseMax(p.head<2>());
  }
  x0_ = 0.5 * (lo.x() + hi.x());
  y0_ = 0.5 * (lo.y() + hi.y());
  half_x_ = std::max(0.5 * (hi.x() - lo.x()), 1e-9);
  half_y_ = std::max(0.5 * (hi.y() - lo.y()), 1e-9);
}

Eigen::Vector2d BoardWarpShape::Basis(double x_m, double y_m) const {
  const double xr = (x_m - x0_) / half_x_;
  const double yr = (y_m - y0_) / half_y_;
  return Eigen::Vector2d(1 - xr * xr, 1 - yr * yr);
}

double BoardWarpShape::Twist(double x_m, double y_m) const {
  return (x_m - x0_) / half_x_ * ((y_m - y0_) / half_y_);
}

Eigen::Vector3d BoardWarpShape::FlexModes(double x_m, double y_m) const {
  const Eigen::Vector2d basis = Basis(x_m, y_m);
  return Eigen::Vector3d(basis.x(), basis.y(), Twist(x_m, y_m));
}

bool TargetSpec::Check(std::string* why) const {
  const std::optional<FieldProblem> problem = FindProblem(*this);
  if (why != nullptr) {
    *why = problem ? problem->field + ": expected " + problem->expected +
                         ", got " + problem->got
                   : "";
  }
  return !problem;
}

TargetSpec LoadTargetSpec(const std::string& path) {
  const YAML::Node root = LoadYamlFile(path, "target file");
  const YamlMapReader reader(path, root, "",
                             "a map of target fields (type, rows, ...)");
  reader.RejectUnknownKeys({"type", "rows", "cols", "square_size_m",
                            "tag_size_m", "tag_spacing", "tag_family",
                            "scale_sigma"});

  TargetSpec target;
  const std::string type_expected = "chessboard or aprilgrid";
  const std::string type = reader.Get<std::string>("type", type_expected);
  if (type == "chessboard") {
    target.type = TargetType::kChessboard;
  } else if (type == "aprilgrid") {
    target.type = TargetType::kAprilGrid;
  } else {
    reader.Fail("type", type_expected, "'" + type + "'");
  }

  const auto read_count = [&](const std::string& field) {
    const std::string expected = ExpectedCount(target.type);
    const int v = reader.Get<int>(field, expected);
    if (v < 2 || v > kMaxRowsOrCols) {
      reader.Fail(field, expected, std::to_string(v));
    }
    return v;
  };
  target.rows = read_count("rows");
  target.cols = read_count("cols");

  const auto read_edge = [&](const std::string& field) {
    const double v = reader.Get<double>(field, ExpectedEdge());
    if (!IsEdgeOk(v)) {
      reader.Fail(field, ExpectedEdge(), root[field].Scalar());
    }
    return v;
  };
  if (target.type == TargetType::kChessboard) {
    target.square_size_m = read_edge("square_size_m");
  } else {
    target.tag_size_m = read_edge("tag_size_m");
    target.tag_spacing = reader.Get<double>("tag_spacing", ExpectedSpacing());
    if (!IsSpacingOk(target.tag_spacing)) {
      reader.Fail("tag_spacing", ExpectedSpacing(),
                  root["tag_spacing"].Scalar());
    }
    if (reader.Has("tag_family")) {
      target.tag_family =
          reader.Get<std::string>("tag_family", kTag36h11Expected);
    }
    if (target.tag_family != kTag36h11) {
      reader.Fail("tag_family", kTag36h11Expected,
                  "'" + target.tag_family + "'");
    }
  }

  if (reader.Has("scale_sigma")) {
    const std::string expected =
        "a relative 1-sigma of the print's size in [0, 0.05]";
    target.scale_sigma = reader.Get<double>("scale_sigma", expected);
    if (!(target.scale_sigma >= 0 && target.scale_sigma <= 0.05)) {
      reader.Fail("scale_sigma", expected, root["scale_sigma"].Scalar());
    }
  }

  // Only cross-field limits are left (more tags than tag36h11 has codes).
  if (const auto problem = FindProblem(target)) {
    throw InputError(path, problem->field, problem->expected, problem->got);
  }
  return target;
}

void EmitTargetSpec(YAML::Emitter& out, const TargetSpec& target) {
  out << YAML::BeginMap;
  out << YAML::Key << "type" << YAML::Value << TargetTypeName(target.type);
  out << YAML::Key << "rows" << YAML::Value << target.rows;
  out << YAML::Key << "cols" << YAML::Value << target.cols;
  if (target.type == TargetType::kChessboard) {
    out << YAML::Key << "square_size_m" << YAML::Value << target.square_size_m;
  } else {
    out << YAML::Key << "tag_size_m" << YAML::Value << target.tag_size_m;
    out << YAML::Key << "tag_spacing" << YAML::Value << target.tag_spacing;
    out << YAML::Key << "tag_family" << YAML::Value << target.tag_family;
  }
  out << YAML::Key << "scale_sigma" << YAML::Value << target.scale_sigma;
  out << YAML::EndMap;
}

void SaveTargetSpec(const TargetSpec& target, const std::string& path) {
  std::string why;
  CHECK(target.Check(&why)) << why;
  YAML::Emitter out;
  out.SetDoublePrecision(17);
  EmitTargetSpec(out, target);
  WriteFileAtomically(path, std::string(out.c_str()) + "\n");
}

}  // namespace mmcal
