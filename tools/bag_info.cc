// mmcal bag-info: what a ROS bag holds (pipeline/bag_info.h): its topics,
// types, counts, rates and time span, and the role each could play in
// `mmcal import` (docs/bags.md, "Importing a capture").
#include "pipeline/bag_info.h"

#include <cstdio>
#include <string>
#include <vector>

#include "tools/commands.h"
#include "tools/flags.h"

namespace mmcal {

int RunBagInfo(int argc, char** argv) {
  std::vector<std::string> bags;
  FlagSet flags(
      "bag-info", "--bag FILE [--bag FILE ...]",
      "Lists what a ROS bag holds: a ROS 1 bag (.bag), an MCAP (.mcap) or a "
      "rosbag2\n"
      "directory (sqlite3 or MCAP storage): each topic's type, message "
      "count, rate\n"
      "(receive times), first and last time in seconds after the bag's "
      "start, and the\n"
      "role it could play in `mmcal import` (scan, servo, left, right, "
      "left_colour,\n"
      "right_colour, left_camera_info, right_camera_info), from its type and "
      "the usual\n"
      "topic names of urg_node / hokuyo_node, dynamixel_motor / "
      "dynamixel_workbench and\n"
      "the MYNT EYE wrapper; then the topic each role would take. Reads the "
      "bag through\n"
      "(docs/bags.md).");
  flags.Add("bag", &bags, "a bag to list (repeatable)");
  int code = 0;
  if (!flags.Parse(argc, argv, 2, &code)) return code;
  if (bags.empty()) {
    std::fprintf(stderr, "mmcal bag-info: --bag is required\n\n%s",
                 flags.Help().c_str());
    return 2;
  }
  for (const std::string& bag : bags) {
    std::fputs(FormatBagSummary(SummarizeBag(bag)).c_str(), stdout);
  }
  return 0;
}

}  // namespace mmcal
