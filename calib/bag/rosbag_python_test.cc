// mmcal's ROS 1 bags against an independent implementation, python3-rosbag
// (Debian's, run as /usr/bin/python3 through scripts/rosbag_fixture.py):
// bags that rosbag writes (uncompressed, bz2 and lz4, its roslz4 frames)
// read in mmcal with the same topics, types, md5sums, message definitions,
// times and values (NaN and +-inf ranges, dynamixel_msgs/JointState from
// genpy, the four image encodings); and the bags mmcal writes read in
// rosbag with the same values, each connection's md5sum being the one genpy
// computes from the definition mmcal stored. Skipped, with the reason, where
// python3-rosbag or python3-sensor-msgs is not installed (scripts/setup.sh
// --tests installs them).
#include <unistd.h>

#include <cstdlib>
#include <fstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "calib/bag/bag.h"
#include "calib/bag/rig_recording_test_util.h"

#include <sys/wait.h>

namespace mmcal {
namespace {

const std::string kPython = "/usr/bin/python3";
const std::string kScript =
    std::string(MMCAL_SOURCE_DIR) + "/scripts/rosbag_fixture.py";
constexpr int kSkip = 77;

class RosbagPython : public rig_test::ScratchDirTest {
 protected:
  RosbagPython() : ScratchDirTest("mmcal_rosbag_python_") {}

  // Runs the script; returns its exit status and fills *output.
  int RunScript(const std::string& args, std::string* output) const {
    if (::access(kPython.c_str(), X_OK) != 0) {
      *output = kPython + " not found";
      return kSkip;
    }
    const std::string log = Path("script.log");
    const std::string command =
        kPython + " " + kScript + " " + args + " > " + log + " 2>&1";
    const int status = std::system(command.c_str());
    std::ifstream in(log);
    *output = std::string(std::istreambuf_iterator<char>(in), {});
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
};

TEST_F(RosbagPython, BagsRosbagWritesReadInMmcal) {
  for (const char* compression : {"none", "bz2", "lz4"}) {
    SCOPED_TRACE(compression);
    const std::string path =
        Path(std::string("rosbag_") + compression + ".bag");
    std::string output;
    const int status = RunScript("write " + path + " " + compression, &output);
    if (status == kSkip) GTEST_SKIP() << "python3-rosbag: " << output;
    ASSERT_EQ(status, 0) << output;
    ASSERT_EQ(DetectBagFormat(path), BagFormat::kRos1);
    std::unique_ptr<BagReader> bag = OpenBag(path);
    // Topics, types, md5sums, definitions, times, every value.
    rig_test::ExpectRig(bag.get(), Serialization::kRos1, 3);
    // The scan's invalid returns, spelled out.
    int scans = 0;
    bag->ForEachMessage(
        {"/scan"}, [&](const std::string&, int64_t, ByteSpan data) {
          LaserScanMsg m;
          Decode(data, Serialization::kRos1, path, &m);
          ASSERT_EQ(m.ranges_m.size(), 6u);
          EXPECT_EQ(m.ranges_m[0], 1.25f + scans);
          EXPECT_TRUE(std::isnan(m.ranges_m[1]));
          EXPECT_EQ(m.ranges_m[2], std::numeric_limits<float>::infinity());
          EXPECT_EQ(m.ranges_m[3], -std::numeric_limits<float>::infinity());
          EXPECT_EQ(m.header.frame_id, "laser");
          EXPECT_EQ(m.header.seq, static_cast<uint32_t>(scans));
          ++scans;
        });
    EXPECT_EQ(scans, 3);
  }
}

TEST_F(RosbagPython, BagsMmcalWritesReadInRosbag) {
  for (const char* compression : {"none", "bz2", "lz4"}) {
    SCOPED_TRACE(compression);
    const std::string path = Path(std::string("mmcal_") + compression + ".bag");
    BagWriteOptions options;
    options.format = BagFormat::kRos1;
    options.compression = compression;
    options.chunk_bytes = 3000;  // several chunks
    rig_test::WriteRig(path, options, 3);
    std::string output;
    const int status = RunScript("check " + path, &output);
    if (status == kSkip) GTEST_SKIP() << "python3-rosbag: " << output;
    EXPECT_EQ(status, 0) << output;
    EXPECT_THAT(output,
                ::testing::HasSubstr("checked 27 messages, 0 problems"));
  }
}

}  // namespace
}  // namespace mmcal
