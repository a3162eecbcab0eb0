"""The bag importer on bags written here with rosbags itself: Range +
Odometry (or /tf) + /tf_static, ROS 1, ROS 2 sqlite3 and MCAP, and a
RosAria-style PointCloud. The imported log must replay to the same map as
the native log the test encodes directly from its own trajectory."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rosbags")
from rosbags.rosbag1 import Writer as Writer1          # noqa: E402
from rosbags.rosbag2 import StoragePlugin, Writer as Writer2   # noqa: E402
from rosbags.typesys import Stores, get_types_from_msg, get_typestore   # noqa: E402

import sonarbridge as sb                               # noqa: E402
from sonarbridge import importers                      # noqa: E402
from sonarbridge.__main__ import main as cli           # noqa: E402
from sonarbridge.protocol import FLAG_POSE_VALID, NO_ECHO_MM, Frame, NativeDecoder, encode  # noqa: E402

T0_S = 1_700_000_000
PERIOD_S = 0.1
CYCLES = 40
# Three sonars: (frame id, x, y, yaw) in base_link. A fov of 0.5 rad and
# float32-exact limits keep the derived rig equal to RIG below.
MOUNTS = [("sonar_0", 0.2, 0.1, 0.5), ("sonar_1", 0.25, 0.0, 0.0), ("sonar_2", 0.2, -0.1, -0.5)]
FOV, Z_MIN, Z_MAX = 0.5, 0.125, 4.0
WALL_X_M = 3.5
RIG = sb.Rig(tuple(sb.Sensor(x, y, yaw, cone_rad=FOV, z_min_m=Z_MIN, z_max_m=Z_MAX, p_max=0.9,
                             sigma_phi_rad=0.3 * FOV) for _, x, y, yaw in MOUNTS), "three")


def pose_at(t: float) -> tuple[float, float, float]:
    """The robot drives a straight line and turns slowly: linear in t, so
    interpolating the odometry is exact. Poses land on whole mm and urad."""
    return 0.5 * t, 0.2 * t, 0.1 * t


def range_at(cycle: int, sensor: int) -> float:
    """The reading of a wall across the drive at x = 3.5 m along the beam
    axis, as float32 (a Range message's type); beyond z_max, and every 7th
    reading (a dropout), no echo (+inf, REP-117)."""
    x, y, th = pose_at(reading_time(cycle))
    _, sx, sy, yaw = MOUNTS[sensor]
    x_s = x + sx * math.cos(th) - sy * math.sin(th)
    c = math.cos(th + yaw)
    r = (WALL_X_M - x_s) / c if c > 0.2 else math.inf
    if (cycle + sensor) % 7 == 3 or r >= Z_MAX:
        return math.inf
    return float(np.float32(r))


def reading_time(cycle: int) -> float:
    """Ring cycles fire half-way between odometry samples."""
    return (cycle + 0.5) * PERIOD_S


def ts_header(ts, t: float, frame: str):
    sec = T0_S + math.floor(t)
    nsec = round((t - math.floor(t)) * 1e9)
    Header, Time = ts.types["std_msgs/msg/Header"], ts.types["builtin_interfaces/msg/Time"]
    kw = {"seq": 0} if "seq" in Header.__dataclass_fields__ else {}
    return Header(**kw, stamp=Time(sec=sec, nanosec=nsec), frame_id=frame)


def quat(ts, yaw: float):
    return ts.types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))


def transform(ts, t: float, parent: str, child: str, x: float, y: float, yaw: float):
    g = ts.types
    return g["geometry_msgs/msg/TransformStamped"](
        header=ts_header(ts, t, parent), child_frame_id=child,
        transform=g["geometry_msgs/msg/Transform"](translation=g["geometry_msgs/msg/Vector3"](x=x, y=y, z=0.0),
                                                   rotation=quat(ts, yaw)))


def messages(ts, pose_source: str = "odom", cloud: bool = False, nan_odom_at: int = -1):
    """(topic, msgtype, t_ns, message) of a drive, in time order; the
    odometry sample nan_odom_at, if any, with a NaN heading."""
    g = ts.types
    out = []
    tf = g["tf2_msgs/msg/TFMessage"]
    out.append(("/tf_static", tf.__msgtype__, 0,
                tf(transforms=[transform(ts, 0.0, "base_link", f, x, y, yaw) for f, x, y, yaw in MOUNTS])))
    for k in range(CYCLES + 1):
        t = k * PERIOD_S
        x, y, th = pose_at(t)
        th = math.nan if k == nan_odom_at else th
        if pose_source == "odom":
            P = g["geometry_msgs/msg/Pose"](position=g["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
                                            orientation=quat(ts, th))
            cov = np.zeros(36, np.float64)
            odom = g["nav_msgs/msg/Odometry"](
                header=ts_header(ts, t, "odom"), child_frame_id="base_link",
                pose=g["geometry_msgs/msg/PoseWithCovariance"](pose=P, covariance=cov),
                twist=g["geometry_msgs/msg/TwistWithCovariance"](
                    twist=g["geometry_msgs/msg/Twist"](linear=g["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
                                                       angular=g["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)),
                    covariance=cov))
            out.append(("/odom", odom.__msgtype__, int((T0_S + t) * 1e9), odom))
        else:
            out.append(("/tf", tf.__msgtype__, int((T0_S + t) * 1e9),
                        tf(transforms=[transform(ts, t, "odom", "base_link", x, y, th)])))
    for c in range(CYCLES):
        t = reading_time(c)
        t_ns = int((T0_S + t) * 1e9) + 1
        if cloud:
            pts = []
            for k, (_, sx, sy, yaw) in enumerate(MOUNTS):
                r = min(range_at(c, k), Z_MAX)
                pts.append(g["geometry_msgs/msg/Point32"](x=sx + r * math.cos(yaw), y=sy + r * math.sin(yaw), z=0.0))
            pts.append(g["geometry_msgs/msg/Point32"](x=0.0, y=0.0, z=0.0))        # a sonar with no reading
            msg = g["sensor_msgs/msg/PointCloud"](header=ts_header(ts, t, "base_link"), points=pts, channels=[])
            out.append(("/RosAria/sonar", msg.__msgtype__, t_ns, msg))
            continue
        for k, (frame, *_rest) in enumerate(MOUNTS):
            R = g["sensor_msgs/msg/Range"]
            msg = R(header=ts_header(ts, t, frame), radiation_type=0, field_of_view=FOV,
                    min_range=Z_MIN, max_range=Z_MAX, range=range_at(c, k))
            out.append(("/sonar", msg.__msgtype__, t_ns, msg))
    return sorted(out, key=lambda m: m[2])


def write_bag(path: Path, kind: str = "ros1", **kw) -> Path:
    """A ROS 1 bag, or a ROS 2 bag folder (sqlite3 or MCAP storage)."""
    if kind == "ros1":
        ts = get_typestore(Stores.ROS1_NOETIC)
        if "tf2_msgs/msg/TFMessage" not in ts.types:      # not in rosbags' noetic store
            ts.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage"))
        writer, serialize = Writer1(path), ts.serialize_ros1
    else:
        ts = get_typestore(Stores.ROS2_HUMBLE)
        plugin = StoragePlugin.MCAP if kind == "mcap" else StoragePlugin.SQLITE3
        writer, serialize = Writer2(path, version=9, storage_plugin=plugin), ts.serialize_cdr
    with writer as w:
        conns = {}
        for topic, typ, t_ns, msg in messages(ts, **kw):
            if topic not in conns:
                conns[topic] = w.add_connection(topic, typ, typestore=ts)
            w.write(conns[topic], t_ns, serialize(msg, typ))
    return path


def direct_log(path: Path, rig: sb.Rig, sensors: list[int]) -> Path:
    """The native log of the same drive, encoded here from pose_at and
    range_at as docs/protocol.md says (mm, urad, 0xFFFF = no echo)."""
    data = b""
    for c in range(CYCLES):
        t = reading_time(c)
        x, y, th = pose_at(t)
        mm = tuple(NO_ECHO_MM if range_at(c, k) >= Z_MAX else round(range_at(c, k) * 1e3) for k in sensors)
        data += encode(Frame(c, round((T0_S + t) * 1e6), round(x * 1e3), round(y * 1e3), round(th * 1e6),
                             FLAG_POSE_VALID, mm))
    path.write_bytes(data)
    return path


def replayed(tmp: Path, log: Path, rig: str) -> np.ndarray:
    out = tmp / f"{log.stem}_map.pgm"
    assert cli(["--replay", str(log), "--rig", rig, "--map-size", "20x20", "--origin=-5,-5",
                "--out", str(out), "--save-every", "0"]) == 0
    return sb.load_map(out.with_suffix(".yaml")).probability


def import_bag(tmp: Path, bag: Path, *extra: str) -> Path:
    log = tmp / f"{bag.stem}.log"
    assert importers.main(["rosbag", str(bag), "-o", str(log), *extra]) == 0
    return log


@pytest.mark.parametrize("kind,pose_source", [("ros1", "odom"), ("ros1", "tf"), ("ros2", "odom"), ("mcap", "odom")])
def test_bag_replays_to_the_map_of_the_direct_log(tmp_path, kind, pose_source):
    name = {"ros1": "drive.bag", "ros2": "drive_db3", "mcap": "drive_mcap"}[kind]
    log = import_bag(tmp_path, write_bag(tmp_path / name, kind, pose_source=pose_source))
    rig = sb.Rig.from_toml(importers.rig_path(log))
    fields = ("x_m", "y_m", "yaw_rad", "cone_rad", "z_min_m", "z_max_m", "p_max", "sigma_phi_rad")
    got_rig, want_rig_v = ([[getattr(s, f) for f in fields] for s in r.sensors] for r in (rig, RIG))
    assert np.array_equal(np.float32(got_rig), np.float32(want_rig_v))     # what the C core sees
    frames = NativeDecoder().feed(log.read_bytes())
    assert len(frames) == CYCLES
    want_rig = tmp_path / "three.rig.toml"
    want_rig.write_text(RIG.to_toml())
    direct = direct_log(tmp_path / "direct.log", RIG, [0, 1, 2])
    assert [f.range_mm for f in frames] == [f.range_mm for f in NativeDecoder().feed(direct.read_bytes())]
    got, want = replayed(tmp_path, log, str(importers.rig_path(log))), replayed(tmp_path, direct, str(want_rig))
    assert np.array_equal(got, want) and (want > 0.7).any()


def test_an_odometry_sample_not_finite_is_left_out_and_said(tmp_path, capsys):
    """Found in review: one NaN heading reached every later pose through
    np.unwrap, and the import failed on a later cycle. The track is linear
    in time, so interpolating over the sample left out is exact."""
    log = import_bag(tmp_path, write_bag(tmp_path / "nan.bag", nan_odom_at=5))
    assert "left out 1: odometry poses not finite" in capsys.readouterr().out
    got = NativeDecoder().feed(log.read_bytes())
    want = NativeDecoder().feed(direct_log(tmp_path / "direct.log", RIG, [0, 1, 2]).read_bytes())
    assert len(got) == len(want) == CYCLES
    for a, b in zip(got, want):
        assert abs(a.x_mm - b.x_mm) <= 1 and abs(a.y_mm - b.y_mm) <= 1
        assert abs(a.theta_urad - b.theta_urad) <= 1


def test_rosaria_point_cloud(tmp_path):
    """Points are echo positions in the robot frame; the 4th sonar never reads."""
    four = sb.Rig(RIG.sensors + (sb.Sensor(-0.2, 0.0, math.pi, cone_rad=FOV, z_min_m=Z_MIN, z_max_m=Z_MAX),), "four")
    rig_file = tmp_path / "four.toml"
    rig_file.write_text(four.to_toml())
    log = import_bag(tmp_path, write_bag(tmp_path / "aria.bag", cloud=True), "--rig", str(rig_file))
    frames = NativeDecoder().feed(log.read_bytes())
    assert len(frames) == CYCLES and all(len(f.range_mm) == 3 for f in frames)
    direct = NativeDecoder().feed(direct_log(tmp_path / "direct.log", RIG, [0, 1, 2]).read_bytes())
    # Points are float32: ranges come back within a mm; no echo stays no echo.
    for a, b in zip(frames, direct):
        assert (a.x_mm, a.y_mm, a.theta_urad) == (b.x_mm, b.y_mm, b.theta_urad)
        for ra, rb in zip(a.range_mm, b.range_mm):
            assert ra == rb if NO_ECHO_MM in (ra, rb) else abs(ra - rb) <= 1
    assert sb.Rig.from_toml(importers.rig_path(log)).sensors == four.sensors[:3]


@pytest.mark.parametrize("damage", ["truncate", "garble"])
def test_damaged_bag_is_refused_in_one_line(tmp_path, capsys, damage):
    data = write_bag(tmp_path / "drive.bag").read_bytes()
    bad = tmp_path / "bad.bag"
    if damage == "truncate":
        bad.write_bytes(data[:len(data) * 2 // 3])
    else:
        bad.write_bytes(data[:20] + bytes(b ^ 0x5A for b in data[20:400]) + data[400:])
    rc = importers.main(["rosbag", str(bad), "-o", str(tmp_path / "x.log")])
    err = capsys.readouterr().err
    assert rc == 1 and err.startswith(f"sonarbridge import: {bad}") and err.count("\n") == 1
    assert not (tmp_path / "x.log").exists()


def test_real_rosaria_bag_if_present(tmp_path):
    """The shared RosAria sample (not in the repository): 8 front sonars of PIONIER1."""
    bag = Path(__file__).resolve().parents[3] / "shared" / "data" / "rosaria-p3dx" / "lab1-moving.bag"
    if not bag.is_file():
        bag = Path("/work/shared/data/rosaria-p3dx/lab1-moving.bag")
    if not bag.is_file():
        pytest.skip("no RosAria sample bag here")
    log = import_bag(tmp_path, bag, "--topic", "/PIONIER1/RosAria/sonar")
    frames = NativeDecoder().feed(log.read_bytes())
    assert len(frames) > 50 and all(len(f.range_mm) == 8 for f in frames)
    # Sonar 0 faces left (+90 degrees): its point (0.069, 5.136) is 5 m from its mount, RosAria's no echo.
    assert frames[0].range_mm[0] == NO_ECHO_MM and frames[0].range_mm[7] == 1920


@pytest.mark.parametrize("window", ["-1", "0", "nan", "inf"])
def test_a_window_that_is_no_duration_is_refused(tmp_path, capsys, window):
    """--window -1 and nan were taken: every cycle then closes at once (or never by time)."""
    bag = write_bag(tmp_path / "drive.bag")
    rc = importers.main(["rosbag", str(bag), "-o", str(tmp_path / "x.log"), "--window", window])
    err = capsys.readouterr().err
    assert rc == 1 and err.count("\n") == 1, err
    assert "--window needs a positive number of seconds" in err
    assert not (tmp_path / "x.log").exists()


@pytest.mark.parametrize("kw", [dict(pose_source="odom"), dict(pose_source="tf"),
                                dict(pose_source="odom", cloud=True)])
def test_a_base_frame_the_bag_lacks_is_named_with_the_frames_it_has(tmp_path, capsys, kw):
    """--base-frame nope was taken: with a PointCloud every echo was left
    in the cloud's own frame (no tf path from nope, silently the identity)."""
    bag = write_bag(tmp_path / "drive.bag", **kw)
    rc = importers.main(["rosbag", str(bag), "-o", str(tmp_path / "x.log"), "--base-frame", "nope"])
    err = capsys.readouterr().err
    assert rc == 1 and err.count("\n") == 1, err
    assert ("--base-frame nope is no frame of the bag's tf tree (its frames: base_link, odom, "
            "sonar_0, sonar_1, sonar_2)") in err
    assert not (tmp_path / "x.log").exists()


def test_the_base_frame_given_with_its_slash_is_the_same_frame(tmp_path):
    bag = write_bag(tmp_path / "drive.bag", pose_source="tf")
    plain = import_bag(tmp_path, bag).read_bytes()
    assert import_bag(tmp_path, bag, "--base-frame", "/base_link").read_bytes() == plain
