"""The ARCOS client against SIPs encoded here, independently, from the
published layout (Pioneer 3 operations manual: header FA FB, byte count,
payload, word-sum checksum high byte first; standard SIP fields in order
type, XPOS, YPOS, THPOS, L VEL, R VEL, BATTERY, STALL L, STALL R, CONTROL,
FLAGS, COMPASS, SONAR COUNT, then (number, range) pairs)."""
from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sonarbridge import arcos, vehicles
from sonarbridge.protocol import FLAG_ODOM_RESET, FLAG_POSE_VALID, NO_ECHO_MM, Frame, decoder_for
from sonarbridge.rig import Rig
import robot_hil as hil


def word_sum(payload: bytes) -> int:
    """The manual's checksum, written from its prose: add 16-bit words
    made of byte pairs (first byte high), keep 16 bits, XOR an odd byte."""
    words = [payload[i] * 256 + payload[i + 1] for i in range(0, len(payload) - 1, 2)]
    total = sum(words) % 65536
    return total ^ payload[-1] if len(payload) % 2 else total


def pkt(payload: bytes) -> bytes:
    c = word_sum(payload)
    return bytes([0xFA, 0xFB, len(payload) + 2]) + payload + bytes([c >> 8, c & 0xFF])


def le16(v: int) -> bytes:
    v &= 0xFFFF
    return bytes([v & 0xFF, v >> 8])


def sip(x: int, y: int, th: int, readings: list[tuple[int, int]], kind: int = 0x32,
        tail: bytes = b"\x00" * 12) -> bytes:
    body = bytes([kind]) + le16(x) + le16(y) + le16(th) + le16(120) + le16(-80)
    body += bytes([127, 0, 0]) + le16(0) + le16(0x0001) + bytes([90, len(readings)])
    for number, rng in readings:
        body += bytes([number]) + le16(rng)
    return pkt(body + tail)  # ARCOS appends more fields after the pairs


def decode(data: bytes, chunk: int | None = None, dec: arcos.ArcosDecoder | None = None):
    dec = dec or arcos.ArcosDecoder()
    step = chunk or max(1, len(data))
    frames = []
    for at in range(0, len(data), step):
        frames += dec.feed(data[at:at + step])
    return frames, dec


def test_published_command_bytes():
    # The manual's own examples: SYNC0, SYNC1 (= OPEN), SYNC2 (= CLOSE).
    assert arcos.command(arcos.SYNC0) == bytes.fromhex("FAFB03000000")
    assert arcos.command(arcos.SYNC1) == bytes.fromhex("FAFB03010001")
    assert arcos.command(arcos.CLOSE) == bytes.fromhex("FAFB03020002")
    # ENABLE 1: command 4, ARGINT 0x3B, argument 1 little-endian.
    assert arcos.command(arcos.ENABLE, 1) == pkt(bytes([4, 0x3B, 1, 0]))
    assert arcos.command(arcos.SONAR, 1) == pkt(bytes([28, 0x3B, 1, 0]))


@given(st.binary(min_size=1, max_size=198))
def test_checksum_matches_the_manual(payload):
    assert arcos.checksum(payload) == word_sum(payload)


def test_sip_fields():
    data = sip(1234, 2000, 1024, [(0, 500), (7, 1500), (15, 5000)])
    [f], dec = decode(data)
    assert (f.x_mm, f.y_mm) == (1234, 2000)
    assert f.theta_urad == round(math.pi / 2 * 1e6)        # 1024/4096 of a turn
    assert f.sensors == (0, 7, 15) and f.range_mm == (500, 1500, 5000)
    assert f.flags & FLAG_POSE_VALID and not f.flags & FLAG_ODOM_RESET
    assert dec.stats.sips == dec.stats.frames_ok == 1 and dec.stats.bytes_discarded == 0


def test_a_sonar_twice_in_one_sip_keeps_its_later_reading():
    """Found by tests/fuzz/py/fuzz_arcos.py: a SIP naming sonar 7 twice
    became a frame naming it twice, one reading applied twice at one pose.
    A frame names each sensor once; the SIP lists readings in firing order,
    so the later one is kept, and the repeat is counted."""
    [f], dec = decode(sip(0, 0, 0, [(0, 500), (7, 1500), (2, 900), (7, 1700)]))
    assert f.sensors == (0, 2, 7) and f.range_mm == (500, 900, 1700)
    assert dec.stats.repeated_sonar == 1 and dec.stats.sonar_readings == 4


@pytest.mark.parametrize("th,deg", [(0, 0.0), (1024, 90.0), (2048, 180.0), (3072, -90.0),
                                    (-1024, -90.0), (4095, -360 / 4096), (-1, -360 / 4096)])
def test_heading_in_4096ths_signed_or_not(th, deg):
    [f], _ = decode(sip(0, 0, th, [(0, 900)]))
    assert f.theta_urad == round(math.radians(deg) * 1e6)


def test_position_unwraps_across_the_15_bit_boundary():
    # Forward across 32767 -> 0, back again, and below the start (negative).
    xs = [32700, 32767, 30, 200, 32760, 100, 0, 32000]
    want = [32700, 32767, 32768 + 30, 32768 + 200, 32760, 32768 + 100, 32768, 32000]
    data = b"".join(sip(x, 5, 0, [(1, 700)]) for x in xs)
    frames, _ = decode(data)
    assert [f.x_mm for f in frames] == want and all(f.y_mm == 5 for f in frames)
    # The 16th bit is not position.
    frames, _ = decode(sip(0x8000 | 100, 0, 0, [(1, 700)]))
    assert frames[0].x_mm == 100
    # Starting at 0 and reversing gives negative coordinates.
    frames, _ = decode(sip(0, 0, 0, [(1, 700)]) + sip(32768 - 250, 0, 0, [(1, 700)]))
    assert [f.x_mm for f in frames] == [0, -250]


def test_distconv_scales_position_not_heading():
    rig = Rig.named("pioneer-p3dx")
    dec = arcos.ArcosDecoder.for_rig(Rig(rig.sensors, rig.name, {"arcos": {"dist_conv_factor": 0.485}}))
    [f], _ = decode(sip(1000, 2000, 1024, [(3, 800)]), dec=dec)
    assert (f.x_mm, f.y_mm, f.theta_urad) == (485, 970, round(math.pi / 2 * 1e6))
    for bad in ({"dist_conv": 1}, {"dist_conv_factor": "half"}, {"dist_conv_factor": 0},
                {"range_conv_factor": [1]}, {"enable_motors": "yes"}):
        with pytest.raises(ValueError):
            arcos.ArcosDecoder.for_rig(Rig(rig.sensors, rig.name, {"arcos": bad}))


def test_sonar_numbers_outside_the_rig_are_counted_not_mapped():
    dec = decoder_for("arcos", Rig.named("pioneer-p3dx"))
    [f], dec = decode(sip(0, 0, 0, [(3, 800), (16, 900), (31, 1000)]), dec=dec)
    assert f.sensors == (3,) and dec.stats.unknown_sonar == 2
    # A SIP with only unknown sonars, or none, is no frame at all.
    frames, dec = decode(sip(0, 0, 0, [(20, 800)]) + sip(0, 0, 0, []))
    assert frames == [] and dec.stats.sips == 2


def test_a_corrupted_last_byte_is_rejected():
    """p2os compares (chksum == high << 8) | low, which is true for any
    low byte when the high byte matches: a flipped last byte got through."""
    good = sip(100, 200, 300, [(2, 1000)])
    for low in range(256):
        if low == good[-1]:
            continue
        frames, dec = decode(good[:-1] + bytes([low]))
        assert frames == [] and dec.stats.crc_errors == 1


def test_every_single_bit_flip_is_caught_and_the_next_sip_still_found():
    bad_src = sip(4321, 1234, 2000, [(0, 400), (5, 2600), (9, 300)])
    # The SIPs after it: more than 200 bytes, so that a count byte flipped
    # upwards is overtaken by the stream and its false packet fails.
    after = b"".join(sip(10 + k, 20, 30, [(4, 1000 + k)]) for k in range(8))
    want, _ = decode(after)
    for i in range(len(bad_src)):
        for bit in range(8):
            corrupted = bytearray(bad_src)
            corrupted[i] ^= 1 << bit
            frames, dec = decode(bytes(corrupted) + after)
            assert frames == want, (i, bit)
            assert dec.stats.crc_errors + dec.stats.bad_headers + dec.stats.bytes_discarded > 0


def test_resync_after_garbage_and_false_headers():
    good = [sip(100 * k, 50, 10 * k, [(k % 16, 300 + k)]) for k in range(5)]
    junk = [b"\x00\x13\xfa", b"\xfa\xfb\xff", b"\xfa\xfb\x05\x01\x02", b"\xfa\xfa\xfb\x01", b"\xfb\xfa"]
    stream = b"".join(j + g for j, g in zip(junk, good))
    for chunk in (1, 2, 7, None):
        frames, dec = decode(stream, chunk)
        assert [f.range_mm[0] for f in frames] == [300 + k for k in range(5)]
        assert dec.stats.frames_ok == 5 and dec.stats.bytes_discarded > 0


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 32767), st.integers(0, 32767), st.integers(-2048, 4095),
                          st.lists(st.tuples(st.integers(0, 15), st.integers(0, 65534)), min_size=1, max_size=16)),
                min_size=1, max_size=6),
       st.lists(st.binary(max_size=12), min_size=6, max_size=6), st.integers(1, 40))
def test_any_garbage_and_chunking_delivers_exactly_the_sips(sips, garbage, chunk):
    stream = b"".join(g + sip(x, y, th, r) for (x, y, th, r), g in zip(sips, garbage))
    frames, _ = decode(stream, chunk)
    # Garbage may itself hold a valid-looking packet only with ~2^-16 odds;
    # hypothesis' small binaries hold no FA FB + count + checksum by chance.
    # Each sonar once, its last reading, in the order of the last ones.
    last = [{n: v for n, v in r} for _, _, _, r in sips]
    order = [sorted(d, key=lambda n, r=r: max(i for i, (m, _) in enumerate(r) if m == n))
             for d, (_, _, _, r) in zip(last, sips)]
    assert [(f.sensors, f.range_mm) for f in frames] == \
        [(tuple(o), tuple(d[n] for n in o)) for d, o in zip(last, order)]


class FakeRobot:
    """The robot's half of the handshake, from the manual: echo SYNC0 and
    SYNC1, answer SYNC2 with name, class and subclass, then OPEN starts SIPs."""

    def __init__(self) -> None:
        self.got: list[bytes] = []
        self.open = False

    def hear(self, data: bytes) -> bytes:
        reply = b""
        while data:
            assert data[:2] == b"\xfa\xfb"
            size = data[2] + 3
            p, data = data[:size], data[size:]
            assert word_sum(p[3:-2]) == p[-2] * 256 + p[-1]
            self.got.append(p)
            cmd = p[3]
            if not self.open and cmd == 1 and len(self.got) > 3:
                self.open = True                 # OPEN, after the three syncs
            elif not self.open and cmd in (0, 1):
                reply += p                       # echo
            elif not self.open and cmd == 2:
                reply += pkt(b"\x02Robbie\0Pioneer\0p3dx-sh\0")
        return reply


def test_handshake_open_enable_sonar_pulse_close():
    dec, robot = arcos.ArcosDecoder(), FakeRobot()
    t = 0.0
    for _ in range(8):
        frames = dec.feed(robot.hear(dec.poll(t)))
        assert frames == []
        t += 0.05
    names = [p[3:-2] for p in robot.got]
    assert names[:6] == [b"\x00", b"\x01", b"\x02", b"\x01", b"\x04\x3b\x01\x00", b"\x1c\x3b\x01\x00"]
    assert dec.state == "open" and dec.robot_name == "Robbie Pioneer p3dx-sh"
    # PULSEs at most 1 s apart, none needed more often than 0.5 s.
    sent_at = []
    while t < 5.0:
        if dec.poll(t):
            sent_at.append(t)
        t += 0.05
    gaps = [b - a for a, b in zip(sent_at, sent_at[1:])]
    assert sent_at and max(gaps) <= 1.0 and min(gaps) >= 0.45
    assert dec.poll(t + 0.6) == arcos.command(arcos.PULSE)
    assert dec.close() == bytes.fromhex("FAFB03020002")
    assert dec.close() == b"" and dec.poll(t + 5) == b""


def test_handshake_retries_and_restarts_on_a_robot_left_open():
    dec = arcos.ArcosDecoder()
    assert dec.poll(0.0) == arcos.command(arcos.SYNC0)
    assert dec.poll(0.2) == b""                         # waits for the echo
    assert dec.poll(0.6) == arcos.command(arcos.SYNC0)  # no echo: again
    # SIPs from a robot a previous client left open: mapped, and the
    # handshake closes it and starts over.
    frames = dec.feed(sip(0, 0, 0, [(1, 999)]))
    assert len(frames) == 1
    assert dec.poll(1.2) == arcos.command(arcos.CLOSE) + arcos.command(arcos.SYNC0)
    assert dec.stats.handshake_restarts == 1


def test_odometry_restarts_after_open():
    # SIPs, then a SYNC2 reply (reconnect), then SIPs from the reset odometry.
    data = sip(30000, 0, 0, [(1, 900)]) + pkt(b"\x02R\0C\0S\0") + sip(10, 0, 0, [(1, 900)])
    frames, _ = decode(data)
    assert [f.x_mm for f in frames] == [30000, 10]
    assert frames[1].flags & FLAG_ODOM_RESET


# ---- hardware in the loop: a Pioneer of sonarbridge.vehicles on a pty ------

def quantised_like_arcos(f: Frame, max_mm: int = 5000) -> Frame:
    """The heading as THPOS carries it: the nearest 4096th of a turn (the
    manual's unit), read back into (-pi, pi]; positions and ranges are mm
    on both wires, and a Pioneer reports no echo as its longest range
    (the rig's z_max, which the mapper reads as no echo too)."""
    units = round(f.theta_urad * 1e-6 / (2 * math.pi) * 4096) % 4096
    theta = units / 4096 * 2 * math.pi
    theta = theta - 2 * math.pi if theta > math.pi else theta
    ranges = tuple(max_mm if r == NO_ECHO_MM else r for r in f.range_mm)
    return replace(f, theta_urad=round(theta * 1e6), range_mm=ranges)


def test_hil_pioneer_maps_as_the_native_path(tmp_path):
    rig = Rig.named("pioneer-p3dx")
    route = hil.slanted_route(tmp_path)   # headings that are no whole 4096th
    bridge, src, talker = hil.run_robot("arcos", "pioneer-p3dx", 4, f"--route={route}")
    sent, damaged = hil.vehicle_report(src)
    native = vehicles.native_frames(hil.DOORWAY, "pioneer-p3dx", 4, route=route)
    s = bridge.decoder.stats
    assert damaged == 0 and sent == len(native) == s.sips == s.frames_ok == bridge.stats.updates > 300
    assert s.crc_errors == s.bad_headers == s.bytes_discarded == s.unknown_sonar == 0
    assert s.sync_replies == 3 and bridge.decoder.robot_name == "sim Pioneer p3dx-sh"
    # Frame by frame: the native readings, the heading in 4096ths.
    want = [quantised_like_arcos(f) for f in native]
    assert [(f.x_mm, f.y_mm, f.theta_urad, f.range_mm) for f in bridge.frames] == \
        [(f.x_mm, f.y_mm, f.theta_urad, f.range_mm) for f in want]
    assert all(f.sensors == tuple(range(16)) for f in bridge.frames)
    # The map: bit for bit the native frames' with that heading ...
    assert np.array_equal(bridge.mapper.logits(), hil.reference_map(rig, want).logits())
    # ... and, against the exact headings (at most 0.044 deg apart), nearly
    # all cells classed alike.
    assert any(f.theta_urad != w.theta_urad for f, w in zip(native, want))
    same, _ = hil.agreement(bridge.mapper, hil.reference_map(rig, native))
    assert same >= 0.99   # measured 0.9987
    assert talker.bytes_sent > 0 and bridge.decoder.state == "closed"


@pytest.mark.parametrize("fault", ["--flip=0.002", "--drop=0.002", "--truncate=0.05", "--garbage=0.3"])
def test_hil_pioneer_faults_are_counted_and_no_sip_invented(tmp_path, fault):
    truth = tmp_path / "truth.log"
    bridge, src, _ = hil.run_robot("arcos", "pioneer-p3dx", 9, fault, f"--truth={truth}")
    sent, damaged = hil.vehicle_report(src)
    clean, _ = decode(truth.read_bytes())
    assert len(clean) == sent and (damaged > 10 or fault.startswith("--garbage"))
    s = bridge.decoder.stats
    # Every undamaged SIP arrived, no damaged one did (a checksum collision
    # has 2^-16 odds per damaged SIP), and each accepted one is the truth.
    assert s.frames_ok == sent - damaged == bridge.stats.updates
    assert s.crc_errors + s.bad_headers >= damaged // 2 and s.bytes_discarded > 0
    if fault.startswith("--garbage"):   # garbage between intact SIPs costs nothing
        assert damaged == 0 and s.frames_ok == sent
    truth_rows = {(f.x_mm, f.y_mm, f.theta_urad, f.range_mm) for f in clean}
    assert all((f.x_mm, f.y_mm, f.theta_urad, f.range_mm) in truth_rows for f in bridge.frames)


# ---- done when: an independently encoded SIP stream, over a pty, mapped --

def test_cli_maps_an_independent_sip_stream_over_a_pty(tmp_path):
    """The bridge CLI against a Pioneer played by this test: the handshake
    as the manual has it, then SIPs encoded here, one in four damaged
    (one payload byte changed); the bridge stops after the good ones and
    says CLOSE."""
    import json
    import threading
    robot = hil.PtyRobot()
    good, damaged, stream = 0, 0, b""
    for k in range(120):
        x = 1000 + 20 * k            # metres along the doorway corridor, no 0xFA byte
        p = bytearray(sip(x, 2000, 3 * k, [((k + j) % 16, 600 + 7 * k + j) for j in range(4)]))
        if k % 4 == 3:
            p[9] ^= 0x10             # inside THPOS .. VEL: the checksum must catch it
            damaged += 1
        else:
            good += 1
        stream += bytes(p)
    stats = tmp_path / "stats.json"
    proc = hil.bridge_cli("--port", robot.slave, "--protocol", "arcos", "--rig", "pioneer-p3dx",
                          "--map-size", "12x7", "--origin", "0,0", "--frames", str(good),
                          "--out", str(tmp_path / "map.pgm"), "--stats-json", str(stats))
    fake = FakeRobot()

    def play():
        sent = False
        t_end = time.monotonic() + 60
        while time.monotonic() < t_end:
            data = robot.read()
            if data:
                reply = fake.hear(data)
                if reply:
                    robot.write(reply)
            if fake.open and not sent:
                robot.write(stream)
                sent = True
            if any(p[3:-2] == b"\x02" for p in fake.got[4:]):   # CLOSE after OPEN
                return
    player = threading.Thread(target=play, daemon=True)
    player.start()
    try:
        out, err = proc.communicate(timeout=90)
    finally:
        player.join(timeout=10)
        robot.close()
    assert proc.returncode == 0, err
    s = json.loads(stats.read_text())
    assert s["protocol"] == "arcos" and s["sips"] == s["frames_ok"] == s["updates"] == good
    assert s["crc_errors"] == damaged and s["sync_replies"] == 3
    # 20 mm per SIP is below the mapper's motion gate: every reading is
    # either applied or counted as taken from an unchanged pose.
    assert s["mapper"]["readings"] + s["mapper"]["stationary"] == 4 * good
    assert s["mapper"]["readings"] > 2 * good
    names = [p[3:-2] for p in fake.got]
    assert names[:6] == [b"\x00", b"\x01", b"\x02", b"\x01", b"\x04\x3b\x01\x00", b"\x1c\x3b\x01\x00"]
    assert names[-1] == b"\x02"                                 # CLOSE on the way out
    assert (tmp_path / "map.pgm").is_file()


def test_cli_refuses_a_bad_arcos_table_in_one_line(tmp_path):
    rig = tmp_path / "rig.toml"
    rig.write_text("[[sensor]]\nx_m = 0\ny_m = 0\nyaw_deg = 0\n[arcos]\ndist_conv = 0.485\n")
    proc = hil.bridge_cli("--port", "loop://", "--protocol", "arcos", "--rig", str(rig),
                          "--out", str(tmp_path / "m.pgm"))
    _, err = proc.communicate(timeout=30)
    lines = [l for l in err.splitlines() if l.strip()]
    assert proc.returncode == 1 and len(lines) == 1 and "unknown key(s) dist_conv" in lines[0], err


# ---- the shipped Pioneer rigs against ARIA's published sonar poses -------

# SonarUnit <n> <x mm> <y mm> <heading deg>, as in ARIA's params/p3dx-sh.p
# and params/p3at-sh.p (AriaCoda); typed here from those files, not from ours.
ARIA_SONAR_UNITS = {
    "pioneer-p3dx": """69 136 90; 114 119 50; 148 78 30; 166 27 10; 166 -27 -10; 148 -78 -30;
        114 -119 -50; 69 -136 -90; -157 -136 -90; -203 -119 -130; -237 -78 -150; -255 -27 -170;
        -255 27 170; -237 78 150; -203 119 130; -157 136 90""",
    "pioneer-p3at": """147 136 90; 193 119 50; 227 79 30; 245 27 10; 245 -27 -10; 227 -79 -30;
        193 -119 -50; 147 -136 -90; -144 -136 -90; -189 -119 -130; -223 -79 -150; -241 -27 -170;
        -241 27 170; -223 79 150; -189 119 130; -144 136 90""",
}


@pytest.mark.parametrize("name", sorted(ARIA_SONAR_UNITS))
def test_shipped_pioneer_rigs_are_arias_sonar_poses(name):
    rig = Rig.named(name)
    units = [tuple(float(v) for v in u.split()) for u in ARIA_SONAR_UNITS[name].split(";")]
    assert len(rig) == len(units) == 16
    for s, (x, y, deg) in zip(rig.sensors, units):
        assert (s.x_m, s.y_m) == pytest.approx((x / 1000, y / 1000), abs=1e-9)
        assert math.degrees(s.yaw_rad) == pytest.approx(deg, abs=1e-9)
        assert s.z_max_m == 5.0 and math.degrees(s.cone_rad) == pytest.approx(30.0)
    assert arcos.ArcosDecoder.for_rig(rig).dist_conv == 1.0
    rig.check(0.1)   # the library takes it at the default resolution


def test_cli_says_close_on_ctrl_c(tmp_path):
    import signal
    import threading
    robot, fake = hil.PtyRobot(), FakeRobot()
    proc = hil.bridge_cli("--port", robot.slave, "--protocol", "arcos", "--rig", "pioneer-p3dx",
                          "--map-size", "12x7", "--origin", "0,0", "--out", str(tmp_path / "map.pgm"))
    stop = threading.Event()

    def play():
        k = 0
        while not stop.is_set():
            reply = fake.hear(robot.read(0.02))
            if reply:
                robot.write(reply)
            if fake.open:
                robot.write(sip(1000 + k, 2000, 0, [(k % 16, 900)]))
                k += 1
    player = threading.Thread(target=play, daemon=True)
    player.start()
    t_end = time.monotonic() + 30
    while sum(p[3] == 0 for p in fake.got[4:]) < 2 and time.monotonic() < t_end:
        time.sleep(0.05)                      # open, and two PULSEs since
    proc.send_signal(signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=30)
        time.sleep(0.3)
    finally:
        stop.set()
        player.join(timeout=5)
        robot.close()
    assert proc.returncode == 0, err
    assert fake.open and fake.got[-1][3:-2] == b"\x02"    # CLOSE, last
    assert (tmp_path / "map.pgm").is_file()


def test_cli_simulated_pioneer_live_equals_its_replay(tmp_path):
    live, replay, stats = hil.live_and_replay("arcos", "pioneer-p3dx", tmp_path)
    assert live == replay and stats["updates"] == stats["sips"] > 500 and stats["crc_errors"] == 0
