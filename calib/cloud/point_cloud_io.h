// Point clouds in memory and on disk: PLY, PCD and plain ASCII XYZ.
//
// A PointCloud is a struct of arrays: positions (float32, metres, in
// whatever frame the producer says: `cloud` for the lidar cloud, `ref` for
// the reference), optional 8-bit colours, and optional named per-point
// scalars (float32 or uint8: range, intensity, flag, sigma, ...).
//
// Writers (docs/evaluation.md, "File formats"):
// - PLY: `format binary_little_endian 1.0`, one `element vertex N` with
//   `property float x`, `y`, `z`, then `property uchar red`, `green`, `blue`
//   when the cloud has colours, then one `property float NAME` or
//   `property uchar NAME` per scalar, in the cloud's order.
// - PCD v0.7, `DATA binary`: FIELDS x y z [rgb] [scalars...], x y z as
//   `F 4`, the colour packed PCL's way (uint32 0x00RRGGBB stored in the
//   bytes of a `F 4` field named rgb), scalars as `F 4` or `U 1`;
//   WIDTH = POINTS = N, HEIGHT 1, VIEWPOINT 0 0 0 1 0 0 0.
// Both are written atomically (calib/core/atomic_file.h).
//
// Readers accept what CloudCompare, MeshLab, Open3D and PCL write:
// - PLY: ascii, binary_little_endian and binary_big_endian 1.0; comments
//   and obj_info; any element order (elements other than `vertex`, e.g.
//   faces, are skipped, lists included); vertex properties in any order and
//   of any PLY type (char uchar short ushort int uint float double and the
//   int8 ... float64 spellings). x, y, z are required; red, green, blue (or
//   diffuse_red, ...) become the colour: uchar/char as they are, ushort as
//   16-bit colour (/257), float/double as [0, 1] (*255), other integer types
//   must lie in [0, 255]. Every other scalar property is kept as a scalar:
//   uchar as uint8, everything else as float32 (double and 32-bit integers
//   lose precision beyond 24 bits). List properties of the vertex are
//   skipped and reported in PointCloudFileInfo::ignored.
// - PCD: v0.5-0.7 headers, DATA ascii, binary and binary_compressed (LZF);
//   fields of TYPE F/I/U and SIZE 1/2/4/8; rgb/rgba packed as float or
//   uint32; fields with COUNT > 1 become scalars NAME_0, NAME_1, ...;
//   padding fields named `_` are skipped.
// - XYZ: one point a line, `x y z` (or `x y z r g b` with 0-255 integer
//   colours, the same column count on every line), separated by blanks or
//   commas; blank lines and lines starting with '#' or '//' are skipped.
// Anything malformed (bad magic, unknown format or type, bad counts,
// truncated or trailing data, a non-finite coordinate unless
// drop_non_finite_points) throws InputError naming the file and the field,
// e.g. "cloud.ply: field 'vertex[12].y': expected a finite coordinate in
// metres, got nan".
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace mmcal {

enum class ScalarType { kFloat32, kUInt8 };

// One named per-point value. Exactly one of f32 / u8 is used (by type).
struct ScalarField {
  std::string name;
  ScalarType type = ScalarType::kFloat32;
  std::vector<float> f32;   // values when type == kFloat32
  std::vector<uint8_t> u8;  // values when type == kUInt8
  size_t size() const {
    return type == ScalarType::kFloat32 ? f32.size() : u8.size();
  }
  double Value(size_t i) const {
    return type == ScalarType::kFloat32 ? f32[i] : u8[i];
  }
};

struct PointCloud {
  std::vector<Eigen::Vector3f> xyz;         // metres, the producer's frame
  std::vector<std::array<uint8_t, 3>> rgb;  // empty, or one per point
  std::vector<ScalarField> scalars;         // each with one value a point
  // The cloud carries colours even when it has no point (so that an empty
  // cloud keeps its layout through a file); a non-empty rgb implies it.
  bool rgb_declared = false;

  size_t size() const { return xyz.size(); }
  bool has_rgb() const { return rgb_declared || !rgb.empty(); }
  const ScalarField* FindScalar(const std::string& name) const;
  ScalarField* FindScalar(const std::string& name);
  // Appends a scalar of size() zeros and returns it (the reference is
  // invalidated by the next AddScalar). CHECK-fails on a name that is not
  // a valid property name ([A-Za-z_][A-Za-z0-9_]*, not x y z red green blue
  // rgb rgba) or already used.
  ScalarField& AddScalar(const std::string& name, ScalarType type);
  // Every array has size() entries, every scalar name is valid and unique;
  // else false and *why names the array.
  bool Check(std::string* why) const;
  // Positions as doubles (for the KD-tree and the solvers).
  std::vector<Eigen::Vector3d> PointsAsDouble() const;
};

// The points at `indices` (in that order) with their colours and scalars.
PointCloud SelectPoints(const PointCloud& cloud,
                        const std::vector<int>& indices);

struct PointCloudReadOptions {
  // Drop points with a NaN or infinite coordinate (organised PCD files
  // mark missing returns so) instead of throwing; the count is reported in
  // PointCloudFileInfo::dropped_non_finite.
  bool drop_non_finite_points = false;
};

// What a reader found besides the points.
struct PointCloudFileInfo {
  std::string format;  // "ply binary_little_endian", "pcd binary", "xyz", ...
  std::vector<std::string> comments;  // PLY comment / PCD '#' lines
  std::vector<std::string> ignored;   // elements / properties / fields not read
  int64_t dropped_non_finite = 0;     // points dropped by the option above
  // PCD VIEWPOINT (tx ty tz qw qx qy qz); identity for other formats.
  std::array<double, 7> viewpoint = {0, 0, 0, 1, 0, 0, 0};
};

// ---- PLY ----
struct PlyWriteOptions {
  std::vector<std::string> comments;  // one `comment` line each (no newlines)
};
// The file's bytes (binary little-endian). CHECK-fails when
// cloud.Check() fails or a comment contains a newline.
std::string EncodePly(const PointCloud& cloud,
                      const PlyWriteOptions& options = {});
// Parses any PLY described above; `file` names it in errors.
PointCloud DecodePly(const std::string& bytes, const std::string& file,
                     const PointCloudReadOptions& options = {},
                     PointCloudFileInfo* info = nullptr);

// The PLY header as written, for callers that require a fixed layout
// (the reference cloud): syntax only, no semantic check beyond the types'
// names being PLY types.
struct PlyProperty {
  std::string name;
  std::string type;  // the scalar type (for a list: its item type)
  bool is_list = false;
  std::string count_type;  // a list's count type
};
struct PlyElement {
  std::string name;
  int64_t count = 0;
  std::vector<PlyProperty> properties;
};
struct PlyHeader {
  std::string format;   // ascii, binary_little_endian or binary_big_endian
  std::string version;  // 1.0
  std::vector<std::string> comments;
  std::vector<PlyElement> elements;
  size_t data_offset = 0;  // first byte after "end_header\n"
};
// Throws InputError for a bad magic ('magic'), a bad or missing format
// ('format'), a bad element line or count ('element' / 'element NAME'), a
// property outside an element or of an unknown type
// ('element NAME.property[i]'), an unknown keyword ('header') and a missing
// end_header ('end_header').
PlyHeader ParsePlyHeader(const std::string& bytes, const std::string& file);

// ---- PCD ----
// The file's bytes (v0.7, DATA binary). CHECK-fails when cloud.Check()
// fails.
std::string EncodePcd(const PointCloud& cloud);
PointCloud DecodePcd(const std::string& bytes, const std::string& file,
                     const PointCloudReadOptions& options = {},
                     PointCloudFileInfo* info = nullptr);

// ---- XYZ ----
PointCloud DecodeXyz(const std::string& bytes, const std::string& file,
                     const PointCloudReadOptions& options = {},
                     PointCloudFileInfo* info = nullptr);

// ---- Files ----
enum class PointCloudFormat { kPly, kPcd, kXyz };
// By the extension (.ply, .pcd, .xyz/.txt/.asc, any case); InputError
// ('extension') otherwise.
PointCloudFormat FormatFromPath(const std::string& path);

void WritePly(const std::string& path, const PointCloud& cloud,
              const PlyWriteOptions& options = {});
void WritePcd(const std::string& path, const PointCloud& cloud);
// WritePly or WritePcd by the extension (XYZ is read-only: InputError).
void WritePointCloud(const std::string& path, const PointCloud& cloud);
// The bytes WritePointCloud writes to `path` (PLY or PCD by its extension).
std::string EncodePointCloud(const std::string& path, const PointCloud& cloud);
// Throws InputError ('extension') unless `path` ends in .ply or .pcd: the
// check a command makes on an output cloud's path before any work.
void RequireWritablePointCloudPath(const std::string& path);
// Reads the whole file and decodes it by the extension; InputError when
// the file cannot be opened or read.
PointCloud ReadPointCloud(const std::string& path,
                          const PointCloudReadOptions& options = {},
                          PointCloudFileInfo* info = nullptr);
// The file's bytes (InputError naming the path when it cannot be read).
std::string ReadFileBytes(const std::string& path);

}  // namespace mmcal
