"""The MAVLink reader against streams pymavlink encodes as a vehicle
would: ranges, poses in NED, frame assembly, faults, and our side of the
talk (HEARTBEAT, stream requests)."""
from __future__ import annotations

import math
import random
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as m

from sonarbridge import mavlink as ml, vehicles
from sonarbridge.protocol import FLAG_ODOM_RESET, NO_ECHO_MM, Frame, decoder_for
from sonarbridge.rig import Rig, Sensor
import robot_hil as hil


class Vehicle:
    """An autopilot (system 1, component 1) packing with pymavlink."""

    def __init__(self, v1: bool = False) -> None:
        self.mav = m.MAVLink(None, srcSystem=1, srcComponent=1)
        self.v1 = v1

    def pack(self, msg) -> bytes:
        data = bytes(msg.pack(self.mav, force_mavlink1=self.v1))
        self.mav.seq = (self.mav.seq + 1) % 256   # as MAVLink.send does
        return data

    def heartbeat(self) -> bytes:
        return self.pack(self.mav.heartbeat_encode(m.MAV_TYPE_GROUND_ROVER, m.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                                   0, 0, m.MAV_STATE_ACTIVE))

    def local(self, t_ms: int, north: float, east: float, yaw_ned: float) -> bytes:
        return (self.pack(self.mav.local_position_ned_encode(t_ms, north, east, 0, 0, 0, 0)) +
                self.pack(self.mav.attitude_encode(t_ms, 0, 0, yaw_ned, 0, 0, 0)))

    def odometry(self, t_ms: int, north: float, east: float, yaw_ned: float, reset: int = 0,
                 frame: int = m.MAV_FRAME_LOCAL_NED) -> bytes:
        q = [math.cos(yaw_ned / 2), 0, 0, math.sin(yaw_ned / 2)]
        return self.pack(self.mav.odometry_encode(t_ms * 1000, frame, m.MAV_FRAME_BODY_FRD, north, east,
                                                  0, q, 0, 0, 0, 0, 0, 0, [math.nan] * 21,
                                                  [math.nan] * 21, reset))

    def distance(self, t_ms: int, sid: int, cm: int, orientation: int = 0, max_cm: int = 300,
                 fov_rad: float = 0.0, quaternion=(0, 0, 0, 0)) -> bytes:
        return self.pack(self.mav.distance_sensor_encode(t_ms, 10, max_cm, cm, m.MAV_DISTANCE_SENSOR_ULTRASOUND,
                                                         sid, orientation, 0, horizontal_fov=fov_rad,
                                                         quaternion=list(quaternion)))


def rig_n(n: int, table: dict | None = None) -> Rig:
    """n sensors; poses of any age unless the table says otherwise."""
    sensors = tuple(Sensor(0.0, 0.0, 2 * math.pi * k / n, cone_rad=0.5, z_min_m=0.1, z_max_m=3.0) for k in range(n))
    return Rig(sensors, f"ring{n}", {"mavlink": {"pose_max_age_ms": 0, **(table or {})}})


def feed_all(dec, data: bytes, chunk: int = 0):
    if not chunk:
        return dec.feed(data)
    out = []
    for at in range(0, len(data), chunk):
        out += dec.feed(data[at:at + chunk])
    return out


@pytest.mark.parametrize("v1", [False, True])
def test_local_position_and_attitude_become_an_enu_pose(v1):
    veh = Vehicle(v1)
    dec = decoder_for("mavlink", rig_n(2))
    # 2 m north, 5 m east, facing east (yaw 90 deg clockwise from north).
    data = veh.heartbeat() + veh.local(100, 2.0, 5.0, math.pi / 2)
    data += veh.distance(100, 0, 123) + veh.distance(100, 1, 250)
    [f] = feed_all(dec, data, 5)
    assert (f.x_mm, f.y_mm, f.theta_urad) == (5000, 2000, 0)
    assert f.range_mm == (1230, 2500) and f.sensors is None and f.timestamp_us == 100_000
    assert dec.stats.messages_ok == 5 and dec.stats.crc_errors == 0
    assert dec.stats.v1_messages == (5 if v1 else 0)


@pytest.mark.parametrize("bad", [math.inf, -math.inf, math.nan])
def test_a_non_finite_attitude_or_position_is_a_bad_pose(bad):
    # Found in review: an ATTITUDE yaw of inf raised out of the decoder
    # (math.fmod), a traceback on a live line.
    veh = Vehicle()
    dec = decoder_for("mavlink", rig_n(1))
    assert feed_all(dec, veh.local(100, 2.0, 5.0, bad) + veh.distance(100, 0, 123)) == []
    assert feed_all(dec, veh.local(200, bad, 5.0, 0.0) + veh.distance(200, 0, 123)) == []
    assert dec.stats.bad_poses == 2
    [f] = feed_all(dec, veh.local(300, 2.0, 5.0, math.pi / 2) + veh.distance(300, 0, 123))
    assert (f.x_mm, f.y_mm, f.theta_urad) == (5000, 2000, 0)


def test_odometry_quaternion_frames_and_reset_counter():
    veh = Vehicle()
    dec = decoder_for("mavlink", rig_n(1))
    yaw = math.radians(30)  # 30 deg clockwise from north = 60 deg CCW from east
    frames = dec.feed(veh.odometry(10, 1.0, -2.0, yaw) + veh.distance(10, 0, 100) +
                      veh.odometry(20, 1.0, -2.0, yaw, reset=1) + veh.distance(20, 0, 100) +
                      veh.odometry(30, 3.0, 4.0, yaw, reset=1, frame=m.MAV_FRAME_LOCAL_FRD) +
                      veh.distance(30, 0, 100))
    a, b, c = frames
    assert (a.x_mm, a.y_mm) == (-2000, 1000)
    assert a.theta_urad == pytest.approx(math.radians(60) * 1e6, abs=1)
    assert not a.flags & FLAG_ODOM_RESET and b.flags & FLAG_ODOM_RESET and not c.flags & FLAG_ODOM_RESET
    # LOCAL_FRD: x forward, y right: ours is y left, yaw anticlockwise.
    assert (c.x_mm, c.y_mm) == (3000, -4000)
    assert c.theta_urad == pytest.approx(-yaw * 1e6, abs=1)


def test_no_echo_beyond_max_distance():
    veh = Vehicle()
    dec = decoder_for("mavlink", rig_n(3))
    data = veh.local(0, 0, 0, 0) + veh.distance(0, 0, 301) + veh.distance(0, 1, 4000) + \
        veh.distance(0, 2, 300)
    [f] = dec.feed(data)
    assert f.range_mm == (NO_ECHO_MM, NO_ECHO_MM, 3000)
    assert f.ranges_m[:2] == [math.inf, math.inf]


def test_readings_gather_into_frames_by_sensor_and_window():
    veh = Vehicle()
    rig = rig_n(3, {"rate_hz": 10})            # window 50 ms
    dec = decoder_for("mavlink", rig)
    data = veh.local(0, 0, 0, 0)
    data += veh.distance(0, 0, 100) + veh.distance(1, 2, 120)          # sensor 1 missing
    data += veh.distance(100, 0, 101) + veh.distance(101, 1, 111) + veh.distance(102, 2, 121)
    data += veh.distance(200, 1, 112) + veh.distance(300, 2, 122)      # 100 ms apart: two frames
    data += veh.distance(400, 7, 99) + b"\xfd"                        # no such sensor
    frames = dec.feed(data)
    assert [(f.sensors, f.range_mm) for f in frames] == [
        ((0, 2), (1000, 1200)), (None, (1010, 1110, 1210)), ((1,), (1120,))]
    assert dec.stats.partial_frames == 2 and dec.stats.unmapped_readings == 1


def test_rig_table_maps_ids_and_orientations():
    veh = Vehicle()
    table = {"sensors": [{"id": 4, "orientation": 2}, {"id": 4, "orientation": 6}, {"sector": 3}]}
    dec = decoder_for("mavlink", rig_n(3, table))
    od = veh.pack(veh.mav.obstacle_distance_encode(
        0, 0, [ml.UNKNOWN_CM] * 3 + [250] + [ml.UNKNOWN_CM] * 68, 5, 20, 400, frame=m.MAV_FRAME_BODY_FRD))
    data = veh.local(0, 0, 0, 0) + veh.distance(0, 4, 150, orientation=6) + \
        veh.distance(0, 4, 160, orientation=2) + od
    [f] = dec.feed(data)
    assert f.range_mm == (1600, 1500, 2500) and f.sensors is None
    # North-aligned sectors turn with the vehicle: not a rig sensor.
    od_global = veh.pack(veh.mav.obstacle_distance_encode(0, 0, [100] * 72, 5, 20, 400, frame=m.MAV_FRAME_GLOBAL))
    assert dec.feed(od_global) == [] and dec.stats.unsupported_frames == 1
    with pytest.raises(ValueError, match="one entry per rig sensor"):
        decoder_for("mavlink", rig_n(2, table))
    for bad in ({"sensors": [{"id": "a"}]}, {"sensors": [{"id": 1, "sector": 2}]}, {"rate_hz": "fast"},
                {"rate_hz": 0}, {"window_ms": -1}, {"rate": 5}):
        with pytest.raises(ValueError):
            decoder_for("mavlink", rig_n(1, bad))


def test_readings_before_any_pose_or_long_after_it_are_counted():
    veh = Vehicle()
    dec = decoder_for("mavlink", Rig(rig_n(1).sensors, "r", {"mavlink": {"rate_hz": 10}}))
    assert dec.pose_max_age_ms == 100.0                     # one stream period
    assert dec.feed(veh.distance(0, 0, 100)) == []
    assert dec.stats.no_pose_readings == 1
    # A pose lost on the way: the next firing must not borrow the last one.
    frames = dec.feed(veh.local(1000, 1, 1, 0) + veh.distance(1050, 0, 100) + veh.distance(1100, 0, 100) +
                      veh.distance(1150, 0, 100))
    assert len(frames) == 1 and dec.stats.stale_pose_readings == 2


def test_unknown_ids_signed_messages_and_sequence_gaps():
    veh = Vehicle()
    dec = decoder_for("mavlink", rig_n(1))
    # A well-framed v2 message with an id no dialect has (0xABCDE).
    unknown = bytes([0xFD, 3, 0, 0, 7, 1, 1, 0xDE, 0xBC, 0x0A, 1, 2, 3, 0x12, 0x34])
    signed = m.MAVLink(None, srcSystem=1, srcComponent=2)
    signed.signing.secret_key = bytes(32)
    signed.signing.sign_outgoing = True
    signed.signing.link_id = 0
    signed.signing.timestamp = 1
    sig_msg = bytes(signed.local_position_ned_encode(0, 0, 0, 0, 0, 0, 0).pack(signed))
    assert sig_msg[2] & 1
    data = veh.local(0, 0, 0, 0) + unknown + sig_msg + veh.distance(0, 0, 100)
    veh.mav.seq = (veh.mav.seq + 5) % 256   # five messages lost
    data += veh.distance(100, 0, 100)
    frames = dec.feed(data)
    assert len(frames) == 2 and dec.stats.unknown_messages == 1
    assert dec.stats.crc_errors == 0 and dec.stats.messages_ok == 5
    assert dec.stats.seq_gaps == 1 and dec.stats.seq_lost == 5
    # The last message is held until the stream says where it ends.
    assert len(dec.feed(unknown)) == 0 and dec.stats.unknown_messages == 1


def test_corrupted_messages_are_counted_and_every_clean_one_accepted():
    """A long pymavlink stream where one in five messages is damaged (a
    byte flipped, or dropped): the reader returns exactly the readings of
    the undamaged messages, whatever the chunking."""
    rng = random.Random(7)
    veh = Vehicle()
    data, want, damaged = veh.local(0, 1, 1, 0.5), [], 0
    for k in range(400):
        msg = bytearray(veh.distance(k, 0, 20 + k % 250))
        if rng.random() < 0.2:
            damaged += 1
            i = rng.randrange(len(msg))
            if rng.random() < 0.5:
                msg[i] ^= 1 << rng.randrange(8)
            else:
                del msg[i]
        else:
            want.append(10 * (20 + k % 250))
        data += bytes(msg)
    for chunk in (0, 1, 13):
        dec = decoder_for("mavlink", rig_n(1))
        frames = feed_all(dec, data, chunk)
        assert [f.range_mm[0] for f in frames] == want
        s = dec.stats
        assert s.messages_ok == len(want) + 2
        assert s.crc_errors + s.bad_headers >= damaged * 0.9 and s.bytes_discarded > 0
        assert s.seq_gaps > 0


def test_heartbeat_and_stream_requests():
    veh = Vehicle()
    dec = decoder_for("mavlink", rig_n(2, {"rate_hz": 5}))
    ground = m.MAVLink(None)
    out = ground.parse_buffer(dec.poll(0.0))
    [hb] = out
    assert hb.get_type() == "HEARTBEAT" and hb.get_srcComponent() == m.MAV_COMP_ID_ONBOARD_COMPUTER
    assert hb.type == m.MAV_TYPE_ONBOARD_CONTROLLER and hb.autopilot == m.MAV_AUTOPILOT_INVALID
    assert dec.poll(0.5) == b""
    dec.feed(veh.heartbeat())
    reqs = ground.parse_buffer(dec.poll(0.6))
    assert {r.param1 for r in reqs} == {m.MAVLINK_MSG_ID_DISTANCE_SENSOR, m.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
                                        m.MAVLINK_MSG_ID_ATTITUDE}
    assert all(r.command == m.MAV_CMD_SET_MESSAGE_INTERVAL and r.param2 == 200_000 and
               (r.target_system, r.target_component) == (1, 1) for r in reqs)
    # Streams that flow are not asked again; the others are, up to 3 times.
    dec.feed(veh.local(0, 0, 0, 0))
    again = [r for r in ground.parse_buffer(dec.poll(2.7)) if r.get_type() == "COMMAND_LONG"]
    assert [r.param1 for r in again] == [m.MAVLINK_MSG_ID_DISTANCE_SENSOR]
    [hb2] = [r for r in ground.parse_buffer(dec.poll(2.7 + 1.0)) if r.get_type() == "HEARTBEAT"]
    assert hb2.get_srcSystem() == 1
    sent = [r.param1 for t in (4.8, 7.0, 9.0, 11.0) for r in ground.parse_buffer(dec.poll(t))
            if r.get_type() == "COMMAND_LONG"]
    assert sent == [m.MAVLINK_MSG_ID_DISTANCE_SENSOR]   # the third and last try
    seqs = [r.get_seq() for r in ground.parse_buffer(dec.poll(20.0))]
    assert seqs and seqs[0] > 0                          # our own sequence runs


def test_a_rig_derived_from_what_the_vehicle_sends(tmp_path):
    veh = Vehicle()
    data = veh.heartbeat() + veh.local(0, 0, 0, 0)
    data += veh.distance(0, 0, 100, orientation=m.MAV_SENSOR_ROTATION_NONE, fov_rad=math.radians(25))
    data += veh.distance(0, 1, 100, orientation=m.MAV_SENSOR_ROTATION_YAW_90, max_cm=450)
    q = (math.cos(math.radians(-30) / 2), 0, 0, math.sin(math.radians(-30) / 2))  # 30 deg left in FRD
    data += veh.distance(0, 2, 100, orientation=m.MAV_SENSOR_ROTATION_CUSTOM, quaternion=q)
    data += veh.distance(0, 3, 100, orientation=m.MAV_SENSOR_ROTATION_PITCH_270)  # looks down

    class Once:
        def __init__(self):
            self.chunks = [data]
        def read(self):
            return self.chunks.pop() if self.chunks else b""
        def finished(self):
            return not self.chunks
    clock = iter(range(100)).__next__
    rig, seen = ml.derive_rig(Once(), None, quiet_s=2, clock=lambda: float(clock()))
    assert seen == data
    assert [round(math.degrees(s.yaw_rad)) for s in rig.sensors] == [0, -90, 30]
    assert [round(math.degrees(s.cone_rad)) for s in rig.sensors] == [25, ml.DEFAULT_CONE_DEG, ml.DEFAULT_CONE_DEG]
    assert [s.z_max_m for s in rig.sensors] == [3.0, 4.5, 3.0]
    path = tmp_path / "rig.toml"
    path.write_text(ml.rig_toml(rig))
    back = Rig.from_toml(path)
    assert len(back) == 3 and back.protocols["mavlink"]["sensors"][1] == {"id": 1, "orientation": 2}
    # The saved rig maps the same stream.
    dec = decoder_for("mavlink", back)
    [f] = dec.feed(data)
    assert f.range_mm == (1000, 1000, 1000)


# ---- hardware in the loop: an autopilot of sonarbridge.vehicles on a pty ---

def quantised_like_mavlink(f: Frame, rig: Rig) -> Frame:
    """Ranges as DISTANCE_SENSOR carries them: whole centimetres (rounded
    half up), past max_distance no echo. Poses travel as float32 metres
    and radians, which round back to the same mm and urad."""
    ranges = []
    for mm, s in zip(f.range_mm, rig.sensors):
        cm = math.floor(mm / 10 + 0.5)
        ranges.append(NO_ECHO_MM if mm == NO_ECHO_MM or cm > round(s.z_max_m * 100) else cm * 10)
    return replace(f, range_mm=tuple(ranges))


@pytest.mark.parametrize("variant", [(), ("--v1",), ("--odometry",)], ids=["v2", "v1", "odometry"])
def test_hil_autopilot_maps_as_the_native_path(tmp_path, variant):
    rig = Rig.paper12()
    route = hil.slanted_route(tmp_path)
    bridge, src, talker = hil.run_robot("mavlink", "paper12", 4, f"--route={route}", *variant)
    sent, damaged = hil.vehicle_report(src)
    packets, _, replies = hil.packet_report(src)
    native = vehicles.native_frames(hil.DOORWAY, "paper12", 4, route=route)
    s = bridge.decoder.stats
    assert damaged == 0 and sent == len(native) == s.frames_ok == bridge.stats.updates > 300
    assert s.partial_frames == s.crc_errors == s.bad_headers == s.bytes_discarded == 0
    assert s.stale_pose_readings == s.no_pose_readings == s.unmapped_readings == 0
    assert packets <= s.messages_ok <= packets + replies and s.stream_acks >= 3
    assert s.v1_messages == (s.messages_ok if variant == ("--v1",) else 0)
    want = [quantised_like_mavlink(f, rig) for f in native]
    assert [(f.x_mm, f.y_mm, f.theta_urad, f.range_mm) for f in bridge.frames] == \
        [(f.x_mm, f.y_mm, f.theta_urad, f.range_mm) for f in want]
    assert np.array_equal(bridge.mapper.logits(), hil.reference_map(rig, want).logits())
    # Against millimetre ranges: centimetres are a fifth of the mapper's
    # sigma (0.05 m), so nearly every cell is classed alike.
    same, _ = hil.agreement(bridge.mapper, hil.reference_map(rig, native))
    assert same >= 0.995   # measured 0.99967, largest probability difference 0.17
    assert talker.bytes_sent > 0


@pytest.mark.parametrize("fault", ["--flip=0.0005", "--drop=0.0005", "--truncate=0.02", "--garbage=0.05"])
def test_hil_autopilot_faults_are_counted_and_nothing_invented(tmp_path, fault):
    rig = Rig.paper12()
    truth = tmp_path / "truth.log"
    bridge, src, _ = hil.run_robot("mavlink", "paper12", 9, fault, f"--truth={truth}")
    packets, damaged, _ = hil.packet_report(src)
    s = bridge.decoder.stats
    assert damaged > 20 or fault.startswith("--garbage")
    # Every undamaged message of the frames was accepted, no damaged one.
    assert s.messages_ok - s.heartbeats_heard - s.stream_acks - s.stream_refusals == packets - damaged
    assert s.crc_errors + s.bad_headers >= damaged // 2 and s.bytes_discarded > 0
    # Each delivered reading is the truth's, at the truth's pose.
    clean = {f.timestamp_us: quantised_like_mavlink(f, rig)
             for f in vehicles.native_frames(hil.DOORWAY, "paper12", 9)}
    assert len(bridge.frames) > 0.8 * len(clean)
    for f in bridge.frames:
        t = clean[f.timestamp_us]
        assert (f.x_mm, f.y_mm) == (t.x_mm, t.y_mm)
        # Heading pi may come back as -pi (float32 yaw_ned, rewrapped).
        assert abs(math.remainder((f.theta_urad - t.theta_urad) * 1e-6, 2 * math.pi)) < 2e-6
        idx = f.sensors if f.sensors is not None else range(len(rig))
        assert all(r == t.range_mm[k] for k, r in zip(idx, f.range_mm))
    if not fault.startswith("--garbage"):
        assert s.partial_frames > 0 and s.stale_pose_readings > 0


# ---- done when: an independent pymavlink stream, over a pty, mapped ------

def test_cli_maps_an_independent_pymavlink_stream_over_a_pty(tmp_path):
    """The bridge CLI against an autopilot played by this test with
    pymavlink: HEARTBEATs until the bridge asks for the streams, then 100
    firings of a 4-sensor rig (pose + 4 DISTANCE_SENSOR), one message in
    eight damaged by a changed payload byte."""
    import json
    import threading
    import time
    rig_file = tmp_path / "rig.toml"
    rig_file.write_text("name = \"four\"\n[defaults]\ncone_deg = 30\nz_min_m = 0.1\nz_max_m = 3.0\n" +
                        "".join(f"[[sensor]]\nx_m = 0\ny_m = 0\nyaw_deg = {a}\n" for a in (0, 90, 180, 270)) +
                        "[mavlink]\nrate_hz = 5\nsensors = [{id = 10}, {id = 11}, {id = 12}, {id = 13}]\n")
    veh = Vehicle()
    messages, damaged = [], 0
    for k in range(100):
        t = 200 * k
        batch = [veh.local(t, 2.0 + 0.02 * k, 3.0, 0.3)]
        batch += [veh.distance(t, 10 + j, 50 + k + 10 * j, orientation=(0, 6, 4, 2)[j]) for j in range(4)]
        messages += [m_ for b in batch for m_ in split_messages(b)]
    wire = b""
    for i, msg in enumerate(messages):
        if i % 8 == 5:
            msg = bytearray(msg)
            msg[12] ^= 0x01                    # a payload byte: the CRC must catch it
            damaged += 1
        wire += bytes(msg)
    robot = hil.PtyRobot()
    stats = tmp_path / "stats.json"
    ground = m.MAVLink(None)
    asked: dict[int, float] = {}
    companions = []

    def play():
        sent = False
        t_end = time.monotonic() + 60
        t_hb = 0.0
        while time.monotonic() < t_end and not sent:
            if time.monotonic() - t_hb > 0.5:
                robot.write(veh.heartbeat())
                t_hb = time.monotonic()
            for msg in ground.parse_buffer(robot.read()) or []:
                if msg.get_type() == "HEARTBEAT":
                    companions.append(msg.get_srcComponent())
                if msg.get_type() == "COMMAND_LONG" and msg.command == m.MAV_CMD_SET_MESSAGE_INTERVAL:
                    asked[int(msg.param1)] = msg.param2
            if {m.MAVLINK_MSG_ID_DISTANCE_SENSOR, m.MAVLINK_MSG_ID_LOCAL_POSITION_NED} <= set(asked):
                robot.write(wire)
                sent = True
        while time.monotonic() < t_end and not done.is_set():
            robot.read()
    done = threading.Event()
    n_frames_possible = 100
    proc = hil.bridge_cli("--port", robot.slave, "--protocol", "mavlink", "--rig", str(rig_file),
                          "--duration", "20", "--save-every", "0",
                          "--out", str(tmp_path / "map.pgm"), "--stats-json", str(stats))
    player = threading.Thread(target=play, daemon=True)
    player.start()
    # Stop the bridge once it has had time for the whole stream.
    deadline = time.monotonic() + 60
    while not (player.is_alive() and asked) and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(3.0)
    proc.send_signal(2)
    try:
        _, err = proc.communicate(timeout=60)
    finally:
        done.set()
        player.join(timeout=5)
        robot.close()
    assert proc.returncode == 0, err
    s = json.loads(stats.read_text())
    valid = len(messages) - damaged
    assert s["protocol"] == "mavlink"
    # Every valid message accepted (+ the heartbeats), every damaged one counted.
    assert s["messages_ok"] - s["heartbeats_heard"] == valid
    assert s["crc_errors"] >= damaged and s["range_readings"] == sum(
        1 for i in range(len(messages)) if i % 6 >= 2 and i % 8 != 5)   # 2 pose + 4 ranges a firing
    # Nothing invented: the map got the readings that arrived with a pose
    # of their firing (a firing whose pose message was damaged is dropped,
    # counted), less at most the last firing's, held for its missing sensor.
    assert s["updates"] == s["frames_ok"] <= n_frames_possible
    placed = s["range_readings"] - s["stale_pose_readings"] - s["no_pose_readings"]
    # Applied or skipped by the mapper's motion gate (a reading from an
    # unchanged pose), each counted once.
    applied = s["mapper"]["readings"] + s["mapper"]["stationary"]
    assert s["stale_pose_readings"] > 0 and 0 <= placed - applied <= 3
    assert asked[m.MAVLINK_MSG_ID_DISTANCE_SENSOR] == 200_000 and m.MAV_COMP_ID_ONBOARD_COMPUTER in companions


def split_messages(data: bytes) -> list[bytes]:
    """pymavlink's own parser cuts a byte string into its messages."""
    parser = m.MAVLink(None)
    return [bytes(msg.get_msgbuf()) for msg in parser.parse_buffer(data) or []]


def test_a_rig_derived_from_body_frame_obstacle_sectors():
    veh = Vehicle()
    dists = [ml.UNKNOWN_CM] * 72
    for k in (0, 1, 2, 70, 71):
        dists[k] = 150
    od = veh.pack(veh.mav.obstacle_distance_encode(0, 0, dists, 0, 20, 500, increment_f=10.0,
                                                   angle_offset=-5.0, frame=m.MAV_FRAME_BODY_FRD))
    probe = ml.MavlinkDecoder(keys=None)
    probe.feed(od)
    rig = ml.derived_rig(probe)
    # Sector k faces angle_offset + 10 k degrees clockwise: anticlockwise, negated.
    assert [round(math.degrees(s.yaw_rad)) for s in rig.sensors] == [5, -5, -15, 25, 15]
    assert all(round(math.degrees(s.cone_rad)) == 10 and s.z_max_m == 5.0 for s in rig.sensors)
    dec = decoder_for("mavlink", Rig(rig.sensors, rig.name, {"mavlink": {**rig.protocols["mavlink"],
                                                                         "pose_max_age_ms": 0}}))
    [f] = dec.feed(veh.local(0, 0, 0, 0) + od)
    assert f.range_mm == (1500,) * 5 and f.sensors is None


def test_cli_simulated_autopilot_live_equals_its_replay(tmp_path):
    live, replay, stats = hil.live_and_replay("mavlink", "paper12", tmp_path)
    assert live == replay and stats["updates"] == stats["frames_ok"] > 500 and stats["crc_errors"] == 0
    assert stats["partial_frames"] == 0 and stats["stream_acks"] >= 3


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 700), st.booleans()), min_size=1, max_size=12),
       st.lists(st.binary(max_size=24), min_size=12, max_size=12), st.integers(1, 64))
# Found by Hypothesis: FE 78 00 before a v1 message reads as a 128-byte
# message of an unknown id whose next byte happened to be a start byte; it
# swallowed the two real messages inside it.
@example([(0, False)] * 4 + [(0, True)] * 5, [b""] * 7 + [b"\xfex\x00", b"\x00" * 10] + [b""] * 3, 1)
def test_any_garbage_and_chunking_delivers_exactly_the_messages(readings, garbage, chunk):
    """Garbage between messages, FD/FE bytes and all, never costs a good
    message nor makes one up (v1 and v2 mixed)."""
    veh, veh1 = Vehicle(), Vehicle(v1=True)
    data = veh.local(0, 1, 1, 0)
    for (cm, v1), junk in zip(readings, garbage):
        data += junk + (veh1 if v1 else veh).distance(0, 0, cm)
    # The stream goes on (as a live one does), so that a false start's
    # claimed length, at most 280 bytes, is overtaken and fails.
    data += b"".join(veh.heartbeat() for _ in range(15))
    dec = decoder_for("mavlink", rig_n(1))
    frames = feed_all(dec, data, chunk)
    assert [f.range_mm[0] for f in frames] == [NO_ECHO_MM if cm > 300 else 10 * cm for cm, _ in readings]
    assert dec.stats.heartbeats_heard >= 14   # an unverifiable false start may hide one
