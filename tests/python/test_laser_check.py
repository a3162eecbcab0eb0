"""experiments/laser_check.py on a bag written here: a Pioneer at rest
facing a wall across its path at x = 1.5 m, its 8 front sonars as a
RosAria PointCloud and a LaserScan of the wall. What each sonar should
hear first is worked out here from the wall's geometry."""
from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rosbags")
from rosbags.rosbag1 import Writer   # noqa: E402
from rosbags.typesys import Stores, get_types_from_msg, get_typestore   # noqa: E402

import sonarbridge as sb             # noqa: E402
from conftest import ROOT            # noqa: E402
from test_import_rosbag import quat, ts_header   # noqa: E402

spec = importlib.util.spec_from_file_location("laser_check", ROOT / "experiments" / "laser_check.py")
lc = importlib.util.module_from_spec(spec)
spec.loader.exec_module(lc)

WALL_X_M = 1.5
RIG = sb.Rig.named("pioneer-p3dx")
FRONT = RIG.sensors[:8]


def nearest_in_cone(s) -> float:
    """The wall's nearest point inside the cone, from the mount: the foot of
    the perpendicular (bearing 0) if the cone holds it, else its edge."""
    off = min(abs(s.yaw_rad), abs(s.yaw_rad) - s.cone_rad / 2) if abs(s.yaw_rad) > s.cone_rad / 2 else 0.0
    return (WALL_X_M - s.x_m) / math.cos(off)


# Sonar 3 hears the wall where the laser sees it, sonar 4 a metre beyond
# (a surface missed), sonar 1 (50 degrees) nothing though the wall is 1.7 m
# out in its cone; the laser sees no wall in sonar 0's cone (90 degrees: the
# wall is 5.5 m out there, past both sensors' range).
READ_M = {k: nearest_in_cone(s) for k, s in enumerate(FRONT)}
READ_M[4] += 1.0
READ_M[0] = READ_M[1] = 5.0
WANT = {3: "agrees", 4: "long: missed the nearest", 1: "no echo", 0: "no laser return in the cone"}


def write_bag(path: Path, robot: str = "R", moving: bool = False, scan: bool = True) -> Path:
    ts = get_typestore(Stores.ROS1_NOETIC)
    g = ts.types
    out = []
    for k in range(12):
        t = 0.1 * k
        x = 0.2 * t if moving else 0.0
        cov = np.zeros(36)
        zero = g["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
        odom = g["nav_msgs/msg/Odometry"](
            header=ts_header(ts, t, f"{robot}/odom"), child_frame_id=f"{robot}/base_link",
            pose=g["geometry_msgs/msg/PoseWithCovariance"](
                pose=g["geometry_msgs/msg/Pose"](position=g["geometry_msgs/msg/Point"](x=x, y=0.0, z=0.0),
                                                 orientation=quat(ts, 0.0)), covariance=cov),
            twist=g["geometry_msgs/msg/TwistWithCovariance"](
                twist=g["geometry_msgs/msg/Twist"](linear=zero, angular=zero), covariance=cov))
        out.append((f"/{robot}/RosAria/pose", odom, t))
        if k in (0, 11):
            continue        # the sonar and scan inside the odometry's span
        pts = [g["geometry_msgs/msg/Point32"](x=s.x_m + READ_M[i] * math.cos(s.yaw_rad),
                                              y=s.y_m + READ_M[i] * math.sin(s.yaw_rad), z=0.0)
               for i, s in enumerate(FRONT)]
        pts += [g["geometry_msgs/msg/Point32"](x=0.0, y=0.0, z=0.0)] * 8     # rear sonars: no reading
        out.append((f"/{robot}/RosAria/sonar",
                    g["sensor_msgs/msg/PointCloud"](header=ts_header(ts, t + 0.01, f"{robot}/sonar_frame"),
                                                   points=pts, channels=[]), t + 0.01))
        if scan:
            a = np.linspace(-math.pi / 2, math.pi / 2, 361)
            r = np.where(np.abs(a) < math.radians(80), WALL_X_M / np.cos(a), math.inf).astype(np.float32)
            out.append((f"/{robot}/scan", g["sensor_msgs/msg/LaserScan"](
                header=ts_header(ts, t + 0.02, "laser"), angle_min=float(a[0]), angle_max=float(a[-1]),
                angle_increment=float(a[1] - a[0]), time_increment=0.0, scan_time=0.1, range_min=0.02,
                range_max=5.6, ranges=r, intensities=np.zeros(0, np.float32)), t + 0.02))
    with Writer(path) as w:
        conns = {}
        for topic, msg, t in sorted(out, key=lambda m: m[2]):
            if topic not in conns:
                conns[topic] = w.add_connection(topic, msg.__msgtype__, typestore=ts)
            w.write(conns[topic], int((1_700_000_000 + t) * 1e9), ts.serialize_ros1(msg, msg.__msgtype__))
    return path


def rows(text: str) -> dict[int, list[str]]:
    """The first table's rows by sonar."""
    out = {}
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip("|").split("|")]
        if len(cells) == 6 and cells[0].isdigit():
            out.setdefault(int(cells[0]), cells)
    return out


def test_each_sonar_against_the_wall_the_laser_sees(tmp_path, capsys):
    bag = write_bag(tmp_path / "rest.bag")
    assert lc.main([str(bag), "--robot", "R", "--laser-x-m", "0"]) == 0
    out = capsys.readouterr().out
    got = rows(out)
    assert sorted(got) == list(range(8))
    for k, want in WANT.items():
        assert got[k][5] == want, (k, got[k])
    # The nearest laser return in sonar 3's cone is the wall's perpendicular foot, 361 beams
    # over 180 degrees resolving it to a few mm.
    assert abs(float(got[3][3].split()[0]) - (WALL_X_M - FRONT[3].x_m)) <= 0.01
    # Every sonar whose reading this test made the wall's nearest point agrees.
    assert all(got[k][5] == "agrees" for k in (1, 2, 5, 6, 7) if abs(READ_M[k] - nearest_in_cone(FRONT[k])) < 1e-9
               and READ_M[k] < 5.0)
    assert out.count("| fm |") == 2 and out.count("| ism |") == 2


@pytest.mark.parametrize("kw,needle", [({"moving": True}, "R moves"), ({"scan": False}, "no LaserScan topic /R/scan")])
def test_a_moving_robot_or_a_bag_without_its_scan_is_one_line(tmp_path, capsys, kw, needle):
    bag = write_bag(tmp_path / "x.bag", **kw)
    assert lc.main([str(bag), "--robot", "R"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("laser_check: ") and needle in err and err.count("\n") == 1
    assert lc.main([str(tmp_path / "nope.bag")]) == 1
    assert "no such bag" in capsys.readouterr().err
