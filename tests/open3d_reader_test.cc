// mmcal's PLY and PCD files against an independent implementation, Open3D
// (python3-open3d 0.16 of Debian, run as /usr/bin/python3 through
// tests/open3d_read_cloud.py): a coloured cloud with the colouriser's
// scalars written by mmcal reads back in Open3D with the same count and
// the same float32 positions and 8-bit colours, bit for bit; and the files
// Open3D writes (binary and ASCII PLY, binary, compressed and ASCII PCD)
// read in mmcal exactly as Open3D itself reads them. Open3D ignores the scalar
// properties (range, flag, sigma); their round trip is
// calib/cloud/point_cloud_io_test.cc's.
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "calib/cloud/point_cloud_io.h"

namespace mmcal {
namespace {

namespace fs = std::filesystem;

const std::string kPython = "/usr/bin/python3";
const std::string kScript =
    std::string(MMCAL_SOURCE_DIR) + "/tests/open3d_read_cloud.py";

struct TempDir {
  fs::path path;
  TempDir() {
    path = fs::temp_directory_path() /
           ("mmcal_open3d_" + std::to_string(::getpid()));
    fs::create_directories(path);
  }
  ~TempDir() { fs::remove_all(path); }
  std::string operator/(const std::string& name) const {
    return (path / name).string();
  }
};

// Runs the script; returns its exit status and fills *output.
int RunScript(const std::string& args, const TempDir& dir,
              std::string* output) {
  const std::string log = dir / "script.log";
  const std::string command =
      kPython + " " + kScript + " " + args + " > " + log + " 2>&1";
  const int status = std::system(command.c_str());
  *output = ReadFileBytes(log);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

// A cloud as the colouriser writes it: positions over a room, colours,
// flag, sigma and range; values using every bit of the float32s.
PointCloud ColouredCloud(int n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> coord(-6.0f, 6.0f);
  std::uniform_int_distribution<int> byte(0, 255);
  PointCloud c;
  for (int i = 0; i < n; ++i) {
    c.xyz.emplace_back(coord(rng), coord(rng), coord(rng) * 0.5f);
    c.rgb.push_back({static_cast<uint8_t>(byte(rng)),
                     static_cast<uint8_t>(byte(rng)),
                     static_cast<uint8_t>(byte(rng))});
  }
  c.xyz[0] = Eigen::Vector3f(0.0f, -0.0f, 1e-30f);
  c.xyz[1] = Eigen::Vector3f(5.6f, -1.0f / 3.0f, 1e4f);
  c.rgb[0] = {0, 0, 0};
  c.rgb[1] = {255, 255, 255};
  ScalarField& flag = c.AddScalar("flag", ScalarType::kUInt8);
  for (int i = 0; i < n; ++i) flag.u8[i] = static_cast<uint8_t>(i % 4);
  ScalarField& sigma = c.AddScalar("sigma", ScalarType::kFloat32);
  for (int i = 0; i < n; ++i) sigma.f32[i] = 0.25f + 0.001f * (i % 100);
  ScalarField& range = c.AddScalar("range", ScalarType::kFloat32);
  for (int i = 0; i < n; ++i) range.f32[i] = c.xyz[i].norm();
  return c;
}

// What Open3D read (the script's raw arrays beside `file`).
struct Open3dRead {
  std::vector<Eigen::Vector3f> xyz;
  std::vector<std::array<uint8_t, 3>> rgb;
};
Open3dRead LoadRaw(const std::string& file) {
  Open3dRead r;
  const std::string xyz = ReadFileBytes(file + ".xyz.f32");
  r.xyz.resize(xyz.size() / 12);
  std::memcpy(static_cast<void*>(r.xyz.data()), xyz.data(), r.xyz.size() * 12);
  if (fs::exists(file + ".rgb.u8")) {
    const std::string rgb = ReadFileBytes(file + ".rgb.u8");
    r.rgb.resize(rgb.size() / 3);
    std::memcpy(r.rgb.data(), rgb.data(), r.rgb.size() * 3);
  }
  return r;
}

void SaveRaw(const PointCloud& c, const std::string& prefix) {
  std::ofstream(prefix + ".xyz.f32", std::ios::binary)
      .write(reinterpret_cast<const char*>(c.xyz.data()), c.size() * 12);
  std::ofstream(prefix + ".rgb.u8", std::ios::binary)
      .write(reinterpret_cast<const char*>(c.rgb.data()), c.size() * 3);
}

// Positions compared bit for bit (so -0 and subnormals count); the index
// of the first difference, or -1.
int64_t FirstDifference(const std::vector<Eigen::Vector3f>& a,
                        const std::vector<Eigen::Vector3f>& b) {
  if (a.size() != b.size()) return 0;
  for (size_t i = 0; i < a.size(); ++i) {
    if (std::memcmp(a[i].data(), b[i].data(), 12) != 0)
      return static_cast<int64_t>(i);
  }
  return -1;
}

// The x86 hosts this runs on are little-endian, which the raw arrays rely
// on.
bool LittleEndianHost() {
  const uint16_t one = 1;
  unsigned char b;
  std::memcpy(&b, &one, 1);
  return b == 1;
}

TEST(Open3dReaderTest, MmcalFilesReadIdenticallyInOpen3d) {
  ASSERT_TRUE(LittleEndianHost());
  ASSERT_TRUE(fs::exists(kPython)) << kPython;
  const TempDir dir;
  constexpr int kPoints = 200000;
  const PointCloud cloud = ColouredCloud(kPoints, 1);
  const std::string ply = dir / "mmcal.ply", pcd = dir / "mmcal.pcd";
  WritePly(ply, cloud, {{"mmcal test cloud"}});
  WritePcd(pcd, cloud);
  std::string out;
  ASSERT_EQ(RunScript("read " + ply + " " + pcd, dir, &out), 0)
      << out << "\n(python3-open3d is needed for " << kPython << ")";
  for (const std::string& file : {ply, pcd}) {
    EXPECT_THAT(
        out, ::testing::HasSubstr(file + " points " + std::to_string(kPoints) +
                                  " colours " + std::to_string(kPoints)))
        << out;
    const Open3dRead r = LoadRaw(file);
    ASSERT_EQ(r.xyz.size(), cloud.size()) << file;
    EXPECT_EQ(FirstDifference(r.xyz, cloud.xyz), -1) << file;
    ASSERT_EQ(r.rgb.size(), cloud.size()) << file;
    EXPECT_TRUE(r.rgb == cloud.rgb) << file;
  }
}

TEST(Open3dReaderTest, Open3dFilesReadInMmcalAsInOpen3d) {
  ASSERT_TRUE(LittleEndianHost());
  ASSERT_TRUE(fs::exists(kPython)) << kPython;
  const TempDir dir;
  constexpr int kPoints = 50000;
  PointCloud cloud = ColouredCloud(kPoints, 2);
  cloud.scalars.clear();
  const std::string prefix = dir / "source";
  SaveRaw(cloud, prefix);
  const std::vector<std::string> files = {
      dir / "o3d.ply", dir / "o3d.pcd", dir / "o3d.compressed.pcd",
      dir / "o3d.ascii.pcd", dir / "o3d.ascii.ply"};
  std::string list;
  for (const std::string& f : files) list += " " + f;
  std::string out;
  ASSERT_EQ(RunScript("write " + prefix + list, dir, &out), 0)
      << out << "\n(python3-open3d is needed for " << kPython << ")";
  ASSERT_EQ(RunScript("read" + list, dir, &out), 0) << out;
  for (const std::string& file : files) {
    PointCloudFileInfo info;
    const PointCloud mine = ReadPointCloud(file, {}, &info);
    const Open3dRead theirs = LoadRaw(file);
    ASSERT_EQ(mine.size(), theirs.xyz.size()) << file;
    EXPECT_EQ(mine.size(), static_cast<size_t>(kPoints)) << file;
    EXPECT_EQ(FirstDifference(mine.xyz, theirs.xyz), -1)
        << file << " " << info.format;
    ASSERT_TRUE(mine.has_rgb()) << file;
    EXPECT_TRUE(mine.rgb == theirs.rgb) << file << " " << info.format;
    // Every file but Open3D's ASCII PLY (6 significant digits) is lossless.
    if (file.find(".ascii.ply") == std::string::npos) {
      EXPECT_EQ(FirstDifference(mine.xyz, cloud.xyz), -1) << file;
      EXPECT_TRUE(mine.rgb == cloud.rgb) << file;
    }
    std::printf("%s: %s, %zu points, read identically by mmcal and Open3D\n",
                fs::path(file).filename().c_str(), info.format.c_str(),
                mine.size());
  }
}

}  // namespace
}  // namespace mmcal
