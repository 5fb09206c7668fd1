#!/usr/bin/python3
"""Open3D as the independent reader and writer of point-cloud files for
tests/open3d_reader_test.cc.

Run with Debian's /usr/bin/python3 (python3-open3d 0.16); other
interpreters on PATH may lack open3d.

  open3d_read_cloud.py read FILE...
      Reads each FILE with open3d.io.read_point_cloud and writes beside it
      FILE.xyz.f32 (the positions as little-endian float32, N x 3) and,
      when it has colours, FILE.rgb.u8 (round(colour * 255) as uint8,
      N x 3). Prints one line a file: "FILE points N colours C".

  open3d_read_cloud.py write PREFIX FILE...
      Reads PREFIX.xyz.f32 and PREFIX.rgb.u8 (as above), builds an Open3D
      cloud (colours = rgb / 255) and writes it to each FILE with
      open3d.io.write_point_cloud: binary, or ASCII when the name ends in
      .ascii.ply / .ascii.pcd, or LZF-compressed for .compressed.pcd.

Exit status 0 on success, 2 on a failure (a file Open3D cannot write or
that reads back empty), 3 when open3d cannot be imported.
"""
import sys

try:
    import numpy as np
    import open3d as o3d
except ImportError as error:  # the test reports this as a failure
    print("cannot import open3d/numpy: %s" % error)
    sys.exit(3)


def read(files):
    for path in files:
        cloud = o3d.io.read_point_cloud(path)
        points = np.asarray(cloud.points)
        if points.shape[0] == 0:
            print("%s: Open3D read no point" % path)
            return 2
        points.astype("<f4").tofile(path + ".xyz.f32")
        colours = 0
        if cloud.has_colors():
            rgb = np.asarray(cloud.colors)
            np.round(rgb * 255.0).astype(np.uint8).tofile(path + ".rgb.u8")
            colours = rgb.shape[0]
        print("%s points %d colours %d" % (path, points.shape[0], colours))
    return 0


def write(prefix, files):
    points = np.fromfile(prefix + ".xyz.f32", dtype="<f4").reshape(-1, 3)
    rgb = np.fromfile(prefix + ".rgb.u8", dtype=np.uint8).reshape(-1, 3)
    cloud = o3d.geometry.PointCloud()
    cloud.points = o3d.utility.Vector3dVector(points.astype(np.float64))
    cloud.colors = o3d.utility.Vector3dVector(rgb.astype(np.float64) / 255.0)
    for path in files:
        ascii = path.endswith(".ascii.ply") or path.endswith(".ascii.pcd")
        compressed = path.endswith(".compressed.pcd")
        if not o3d.io.write_point_cloud(path, cloud, write_ascii=ascii,
                                        compressed=compressed):
            print("%s: Open3D could not write it" % path)
            return 2
        print("%s written" % path)
    return 0


def main(argv):
    if len(argv) >= 2 and argv[0] == "read":
        return read(argv[1:])
    if len(argv) >= 3 and argv[0] == "write":
        return write(argv[1], argv[2:])
    print(__doc__)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
