#!/usr/bin/python3
"""ROS 1 bags through python3-rosbag, the independent side of
calib/bag/rosbag_python_test.cc (docs/bags.md, "Tests").

  rosbag_fixture.py write OUT.bag {none,bz2,lz4}
      writes a rig's recording with python3-rosbag: the topics and values of
      calib/bag/rig_recording_test_util.h (three messages a topic; /scan with
      NaN and +-inf ranges, /tilt_controller/state as dynamixel_msgs/JointState,
      whose class genpy generates from its .msg definition, the mynteye
      images in mono8, mono16, bgr8 and rgb8, camera info, joint states,
      Float64).
  rosbag_fixture.py check IN.bag
      reads a bag (one mmcal wrote) with python3-rosbag and checks every
      connection's md5sum against the one genpy computes from the bag's
      message definition (and, for std_msgs and sensor_msgs, against Debian's
      generated classes), every type, and every message's values.

  rosbag_fixture.py capture OUT.bag {urg,hokuyo}
      writes a small capture of the rig as the drivers publish it, the
      independent input of pipeline/bag_import_test.cc: /scan as urg_node
      (the URG-04LX's 682 beams from step 44 to 725, error returns as NaN
      and as 1-19 mm codes) or hokuyo_node (+inf, -inf and NaN) gives it,
      /tilt_controller/state (dynamixel_msgs/JointState, dynamixel_motor)
      at 50 Hz over a stop-and-go sweep of 5 stops of 2 scans,
      /mynteye/{left,right}/image_mono (mono8, three board poses each moving
      in for a frame, then held three) and image_color (bgr8, the scene),
      /mynteye/left/camera_info. The C++ test checks what mmcal imports from
      it against the values here (CAPTURE_* below).

Exits 0 when done, 1 on a mismatch (printed), 77 when python3-rosbag or
python3-sensor-msgs is not installed.
"""
import math
import sys

try:
    import genpy
    import genpy.dynamic
    import rosbag
    import sensor_msgs.msg
    import std_msgs.msg
except ImportError as e:  # the test skips with this reason
    print("python3-rosbag / python3-sensor-msgs not installed: %s" % e)
    sys.exit(77)

FIRST_S = 1700000000
N = 3

# dynamixel_msgs/JointState as dynamixel_motor's dynamixel_msgs defines it.
DYNAMIXEL_MSG = """Header header
string name         # joint name
int32[] motor_ids   # motor ids controlling this joint
int32[] motor_temps # motor temperatures, same order as motor_ids

float64 goal_pos    # commanded position (in radians)
float64 current_pos # current joint position (in radians)
float64 error       # error between commanded and current positions (in radians)
float64 velocity    # current joint speed (in radians per second)
float64 load        # current load
bool is_moving      # is joint currently in motion

"""


def dynamixel_class():
    full = (DYNAMIXEL_MSG + "\n" + "=" * 80 + "\nMSG: std_msgs/Header\n" +
            std_msgs.msg.Header._full_text)
    return genpy.dynamic.generate_dynamic("dynamixel_msgs/JointState",
                                          full)["dynamixel_msgs/JointState"]


# name, type, header stamp nanoseconds after the second, image encoding
TOPICS = [
    ("/scan", "sensor_msgs/LaserScan", 123456789, ""),
    ("/tilt_controller/state", "dynamixel_msgs/JointState", 500000000, ""),
    ("/mynteye/left/image_mono", "sensor_msgs/Image", 250000000, "mono8"),
    ("/mynteye/left/image_mono16", "sensor_msgs/Image", 250000000, "mono16"),
    ("/mynteye/left/image_color", "sensor_msgs/Image", 250000000, "bgr8"),
    ("/mynteye/right/image_rgb", "sensor_msgs/Image", 260000000, "rgb8"),
    ("/mynteye/left/camera_info", "sensor_msgs/CameraInfo", 250000000, ""),
    ("/joint_states", "sensor_msgs/JointState", 750000000, ""),
    ("/tilt_angle", "std_msgs/Float64", 0, ""),
]
BYTES_PER_PIXEL = {"mono8": 1, "mono16": 2, "bgr8": 3, "rgb8": 3}


def header(i, offset_ns, frame):
    return std_msgs.msg.Header(seq=i, stamp=genpy.Time(FIRST_S + i, offset_ns),
                               frame_id=frame)


def receive_time(i, offset_ns):
    return genpy.Time(FIRST_S + i, offset_ns + 10000000)


def expected(topic, i, dynamixel):
    """The message i of a topic, as rig_recording_test_util.h builds it."""
    name, type_, offset, encoding = topic
    if type_ == "sensor_msgs/LaserScan":
        return sensor_msgs.msg.LaserScan(
            header=header(i, offset, "laser"), angle_min=-2.09375,
            angle_max=2.09375, angle_increment=0.005859375,
            time_increment=1.52587890625e-05, scan_time=0.03125,
            range_min=0.015625, range_max=5.5,
            ranges=[1.25 + i, float("nan"), float("inf"), float("-inf"), 0.5,
                    5.59375],
            intensities=[100, 200, 300, 400, 500, 600] if i % 2 else [])
    if type_ == "dynamixel_msgs/JointState":
        goal = -0.25 + 0.5 * i
        return dynamixel(header=header(i, offset, ""), name="tilt_joint",
                         motor_ids=[7], motor_temps=[38 + i], goal_pos=goal,
                         current_pos=goal + 0.0625, error=0.0625,
                         velocity=0.1 * (i + 1), load=-0.03125 * i,
                         is_moving=(i % 2 == 1))
    if type_ == "sensor_msgs/Image":
        step = 6 * BYTES_PER_PIXEL[encoding]
        return sensor_msgs.msg.Image(
            header=header(i, offset, "mynteye_left"), height=4, width=6,
            encoding=encoding, is_bigendian=0, step=step,
            data=bytes((k + 10 * i) & 0xFF for k in range(4 * step)))
    if type_ == "sensor_msgs/CameraInfo":
        return sensor_msgs.msg.CameraInfo(
            header=header(i, offset, "mynteye_left"), height=480, width=752,
            distortion_model="plumb_bob", D=[-0.3, 0.1, 0.001, -0.002, 0.0],
            K=[700.5, 0, 376.25, 0, 701.5, 240.75, 0, 0, 1],
            R=[1, 0, 0, 0, 1, 0, 0, 0, 1],
            P=[700.5, 0, 376.25, 0, 0, 701.5, 240.75, 0, 0, 0, 1, 0])
    if type_ == "sensor_msgs/JointState":
        return sensor_msgs.msg.JointState(header=header(i, offset, ""),
                                          name=["tilt_joint"],
                                          position=[0.1 * i], velocity=[0.2],
                                          effort=[])
    return std_msgs.msg.Float64(data=0.5 * i - 1.0)


def write(path, compression):
    dynamixel = dynamixel_class()
    with rosbag.Bag(path, "w", compression=compression) as bag:
        bag.chunk_threshold = 4000  # several chunks
        for i in range(N):
            for topic in TOPICS:
                bag.write(topic[0], expected(topic, i, dynamixel),
                          receive_time(i, topic[2]))
    print("wrote %s (%s)" % (path, compression))
    return 0


def same(a, b):
    """Field by field; floats equal or both NaN; sequences element-wise."""
    if hasattr(a, "__slots__") and hasattr(b, "__slots__"):
        return all(same(getattr(a, s), getattr(b, s)) for s in a.__slots__)
    if isinstance(a, float) or isinstance(b, float):
        return (math.isnan(a) and math.isnan(b)) or a == b
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    return a == b


def check(path):
    dynamixel = dynamixel_class()
    debian = {
        "sensor_msgs/LaserScan": sensor_msgs.msg.LaserScan,
        "sensor_msgs/Image": sensor_msgs.msg.Image,
        "sensor_msgs/CameraInfo": sensor_msgs.msg.CameraInfo,
        "sensor_msgs/JointState": sensor_msgs.msg.JointState,
        "std_msgs/Float64": std_msgs.msg.Float64,
        "dynamixel_msgs/JointState": dynamixel,
    }
    problems = []
    seen = {}
    with rosbag.Bag(path) as bag:
        for c in bag._connections.values():
            generated = genpy.dynamic.generate_dynamic(
                c.datatype, c.msg_def)[c.datatype]
            if generated._md5sum != c.md5sum:
                problems.append("%s: md5sum %s, its definition gives %s" %
                                (c.topic, c.md5sum, generated._md5sum))
            if debian[c.datatype]._md5sum != c.md5sum:
                problems.append("%s: md5sum %s, Debian's %s has %s" %
                                (c.topic, c.md5sum, c.datatype,
                                 debian[c.datatype]._md5sum))
        by_name = {t[0]: t for t in TOPICS}
        for name, msg, t in bag.read_messages():
            topic = by_name[name]
            i = seen.get(name, 0)
            seen[name] = i + 1
            if msg._type != topic[1]:
                problems.append("%s: type %s" % (name, msg._type))
            if t != receive_time(i, topic[2]):
                problems.append("%s %d: time %s" % (name, i, t))
            if not same(msg, expected(topic, i, dynamixel)):
                problems.append("%s %d: %s" % (name, i, msg))
    for name, _, _, _ in TOPICS:
        if seen.get(name, 0) != N:
            problems.append("%s: %d messages" % (name, seen.get(name, 0)))
    for p in problems:
        print(p)
    print("checked %d messages, %d problems" % (sum(seen.values()),
                                                len(problems)))
    return 1 if problems else 0


# The capture (pipeline/bag_import_test.cc, RosbagPythonCapture, holds the
# same numbers).
CAPTURE_BEAMS = 682  # URG-04LX through urg_node: SCIP steps 44..725
CAPTURE_STOPS = 5
CAPTURE_SCANS_PER_STOP = 2
CAPTURE_SWEEP_START_S = 3.0
CAPTURE_STOP_PERIOD_S = 0.6


def capture_stop_angle(j):
    return -0.2 + 0.1 * j


def capture_beta(t):
    """The servo: at stop j for 0.3 s from its first scan, then moving."""
    j = int(math.floor((t - CAPTURE_SWEEP_START_S) / CAPTURE_STOP_PERIOD_S))
    j = max(-1, min(CAPTURE_STOPS - 1, j))
    if j < 0:
        return capture_stop_angle(0)
    into = t - (CAPTURE_SWEEP_START_S + CAPTURE_STOP_PERIOD_S * j)
    if j + 1 >= CAPTURE_STOPS or into <= 0.3:
        return capture_stop_angle(j)
    w = min(1.0, (into - 0.3) / 0.15)
    return capture_stop_angle(j) + w * 0.1


def capture_ranges(driver, k):
    ranges = [1.5 + 0.001 * (i % 100) + 0.01 * k for i in range(CAPTURE_BEAMS)]
    for i in range(CAPTURE_BEAMS):
        if driver == "urg":
            if i % 50 == 0:
                ranges[i] = float("nan")
            elif i % 50 == 1:
                ranges[i] = 0.019
        else:
            if i % 50 == 0:
                ranges[i] = float("inf")
            elif i % 50 == 1:
                ranges[i] = float("-inf")
            elif i % 50 == 2:
                ranges[i] = float("nan")
    return ranges


def checker(width, height, x0, channels):
    data = bytearray()
    for y in range(height):
        for x in range(width):
            v = 128
            if x0 <= x < x0 + 16 and 12 <= y < 28:
                v = 230 if ((x - x0) // 4 + (y - 12) // 4) % 2 else 30
            data.extend([v] * channels)
    return bytes(data)


def at(t):
    return genpy.Time(FIRST_S) + genpy.Duration.from_sec(t)


def capture(path, driver):
    dynamixel = dynamixel_class()
    messages = []  # (receive time s, topic, message)
    frame = 0
    t = 0.0
    for p in range(3):
        for f in range(-1, 3):
            x0 = 6 + 14 * p + (8 if f < 0 else 0)
            for side, shift in (("left", 0), ("right", -3)):
                messages.append((t + 0.01, "/mynteye/%s/image_mono" % side,
                                 sensor_msgs.msg.Image(
                                     header=std_msgs.msg.Header(
                                         seq=frame, stamp=at(t),
                                         frame_id="mynteye_%s_frame" % side),
                                     height=48, width=64, encoding="mono8",
                                     is_bigendian=0, step=64,
                                     data=checker(64, 48, x0 + shift, 1))))
            frame += 1
            t += 0.1
    for f in range(3):
        t = 2.0 + 0.1 * f
        for side, x0 in (("left", 20), ("right", 16)):
            messages.append((t + 0.01, "/mynteye/%s/image_color" % side,
                             sensor_msgs.msg.Image(
                                 header=std_msgs.msg.Header(
                                     seq=f, stamp=at(t),
                                     frame_id="mynteye_%s_frame" % side),
                                 height=48, width=64, encoding="bgr8",
                                 is_bigendian=0, step=192,
                                 data=checker(64, 48, x0, 3))))
        messages.append((t + 0.01, "/mynteye/left/camera_info",
                         sensor_msgs.msg.CameraInfo(
                             header=std_msgs.msg.Header(seq=f, stamp=at(t)),
                             height=48, width=64, distortion_model="plumb_bob",
                             D=[0.0] * 5, K=[50, 0, 32, 0, 50, 24, 0, 0, 1],
                             R=[1, 0, 0, 0, 1, 0, 0, 0, 1],
                             P=[50, 0, 32, 0, 0, 50, 24, 0, 0, 0, 1, 0])))
    two_pi = 2 * math.pi
    k = 0
    for j in range(CAPTURE_STOPS):
        for r in range(CAPTURE_SCANS_PER_STOP):
            t = CAPTURE_SWEEP_START_S + CAPTURE_STOP_PERIOD_S * j + 0.1 * r
            messages.append((t + 0.07, "/scan", sensor_msgs.msg.LaserScan(
                header=std_msgs.msg.Header(seq=k, stamp=at(t), frame_id="laser"),
                angle_min=(44 - 384) * two_pi / 1024,
                angle_max=(725 - 384) * two_pi / 1024,
                angle_increment=two_pi / 1024, time_increment=0.1 / 1024,
                scan_time=0.1, range_min=0.02, range_max=5.6,
                ranges=capture_ranges(driver, k), intensities=[])))
            k += 1
    i = 0
    while 2.8 + 0.02 * i <= 6.1:
        t = 2.8 + 0.02 * i
        beta = capture_beta(t)
        messages.append((t + 0.002, "/tilt_controller/state", dynamixel(
            header=std_msgs.msg.Header(seq=i, stamp=at(t)), name="tilt_joint",
            motor_ids=[1], motor_temps=[40], goal_pos=beta, current_pos=beta,
            error=0.0, velocity=0.0, load=0.0, is_moving=False)))
        i += 1
    messages.sort(key=lambda m: m[0])
    with rosbag.Bag(path, "w", compression="lz4") as bag:
        for receive, topic, msg in messages:
            bag.write(topic, msg, at(receive))
    print("wrote %s (%s, %d messages)" % (path, driver, len(messages)))
    return 0


if __name__ == "__main__":
    if (len(sys.argv) == 4 and sys.argv[1] == "capture" and
            sys.argv[3] in ("urg", "hokuyo")):
        sys.exit(capture(sys.argv[2], sys.argv[3]))
    if len(sys.argv) == 4 and sys.argv[1] == "write":
        sys.exit(write(sys.argv[2], sys.argv[3]))
    if len(sys.argv) == 3 and sys.argv[1] == "check":
        sys.exit(check(sys.argv[2]))
    print(__doc__)
    sys.exit(2)
