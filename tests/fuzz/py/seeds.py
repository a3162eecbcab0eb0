"""Writes the atheris harnesses' seeds into tests/fuzz/corpus/<name>/ (run
with .venv's python after changing a harness's input layout; commit the
result). Each seed is a first byte (fuzzlib.chunked's chunking seed, or
the importers' format) and the stream or file: clean traffic from the
simulated robots (sonarbridge.vehicles), then damaged copies of it."""
from __future__ import annotations

import hashlib
import random
from pathlib import Path

from sonarbridge import arcos
from sonarbridge import protocol as proto
from sonarbridge.mavlink import MavlinkDecoder, SensorKey, mav
from sonarbridge.rig import Rig
from sonarbridge.vehicles import Autopilot, Pioneer

CORPUS = Path(__file__).resolve().parents[1] / "corpus"


def frames(n: int, sensors: int, seed: int = 1) -> list[proto.Frame]:
    rng = random.Random(seed)
    return [proto.Frame(k, 100_000 * k, 20 * k, -5 * k, (k * 50_000) % 3_000_000,
                        proto.FLAG_POSE_VALID,
                        tuple(rng.choice([proto.NO_ECHO_MM, rng.randrange(100, 5000)])
                              for _ in range(sensors)))
            for k in range(n)]


def talk(decoder, robot, steps: int = 40) -> bytes:
    """The robot's bytes of a session driven by the decoder's own talk."""
    out = b""
    for k in range(steps):
        now = 0.1 * k
        for reply in robot.hear(decoder.poll(now), now):
            out += reply
            decoder.feed(reply)
        for packet in robot.next_frame(now) or []:
            out += packet
            decoder.feed(packet)
    return out


def damaged(stream: bytes, rng: random.Random) -> list[bytes]:
    flips = bytearray(stream)
    for _ in range(max(1, len(flips) // 50)):
        flips[rng.randrange(len(flips))] ^= 1 << rng.randrange(8)
    cut = stream[:len(stream) // 2] + stream[len(stream) // 2 + 7:]
    noise = bytes(rng.randrange(256) for _ in range(40))
    return [bytes(flips), cut, noise + stream[:200] + noise, stream[:len(stream) * 2 // 3]]


def save(name: str, seeds: list[bytes]) -> None:
    folder = CORPUS / name
    folder.mkdir(parents=True, exist_ok=True)
    for s in seeds:
        (folder / hashlib.sha1(s).hexdigest()[:16]).write_bytes(s)
    print(f"{name}: {len(seeds)} seeds")


def streams(name: str, clean: list[bytes], rng: random.Random) -> None:
    seeds = []
    for s in clean:
        for body in [s, *damaged(s, rng)]:
            seeds += [b"\0" + body, bytes((rng.randrange(1, 256),)) + body]
    save(name, seeds)


def main() -> None:
    rng = random.Random(12)
    native = b"".join(proto.encode(f) for f in frames(6, 12))
    one = proto.encode(frames(1, 32)[0])
    fake_sync = proto.SYNC + bytes((proto.VERSION, 30, 12)) + native
    streams("native", [native, one, fake_sync, one[:-1] + native], rng)

    pioneer = talk(arcos.ArcosDecoder(n_sensors=16), Pioneer(Rig.named("pioneer-p3dx"),
                                                             frames(8, 16)))
    streams("arcos", [pioneer, pioneer[-120:]], rng)

    rig = Rig.named("robond8")
    def decoder() -> MavlinkDecoder:
        return MavlinkDecoder(keys=[SensorKey(id=k) for k in range(4)] +
                              [SensorKey(sector=k) for k in range(4)])
    v2 = talk(decoder(), Autopilot(rig, frames(5, 8)))
    v1 = talk(decoder(), Autopilot(rig, frames(5, 8), v1=True))
    odo = talk(decoder(), Autopilot(rig, frames(5, 8), odometry=True))
    m = mav.MAVLink(None, srcSystem=1, srcComponent=1)
    dist = [300, 400, 65535, 500] + [65535] * 68
    obstacles = b"".join(bytes(m.obstacle_distance_encode(100_000 * k, 0, dist, 0, 10, 500,
                                                          90.0, 0.0, mav.MAV_FRAME_BODY_FRD).pack(m))
                         for k in range(3))
    streams("mavlink", [v2, v1, odo, v2[:300] + obstacles], rng)

    poses = "".join(f"{100 * k} {20 * k} {-5 * k} {30 * k}\n" for k in range(6))
    meas = "".join(f"{100 * k} " + " ".join(str(300 + 100 * j + k) for j in range(7)) + " 5010\n"
                   for k in range(6))
    robond = (poses + "\x1e" + meas).encode()
    csv = ("t,x,y,theta,r1,r2,r3,r4,r5,r6,r7,r8\n" +
           "".join(f"{0.1 * k},{0.02 * k},0,{0.01 * k},1.0,,inf,-inf,2.5,0.3,4.9,nan\n"
                   for k in range(6))).encode()
    offsets = " ".join(f"{0.1 * j:.2f} 0.00 {0.7 * j:.2f}" for j in range(4))
    carmen = ("# CARMEN\n" +
              "".join(f"ODOM {0.1 * k} 0 0 0 0 0 {k * 0.5} host {k * 0.5}\n" for k in range(4)) +
              "".join(f"SONAR 0.26 4 1.0 2.0 5.5 0.3 {offsets} {0.2 + 0.4 * k} host 0\n"
                      for k in range(3)) + "FLASER 1 2 3\n").encode()
    seeds = []
    for mode, text in ((0, robond), (1, csv), (5, csv), (9, csv), (2, carmen)):
        for body in [text, *damaged(text, rng)]:
            seeds.append(bytes((mode,)) + body)
    save("importers", seeds)
    sidecars()


def sidecars() -> None:
    """Sidecars as --record and the importers write them, and edited."""
    from sonarbridge import Mapper
    from sonarbridge.logmeta import Grid, LogMeta, meta_bytes
    p3dx = Rig.named("pioneer-p3dx")
    docs = [meta_bytes(LogMeta.of(Mapper(8.0, 6.0, 0.1, (-4.0, -3.0), Rig.paper12(), method="fm"),
                                  frames=500, source="simulate")),
            meta_bytes(LogMeta.of(Mapper(5.0, 5.0, 0.05, (0.0, 0.0), p3dx, method="ism",
                                         clear_on_no_echo=0, l_occ=0.9), protocol="arcos")),
            meta_bytes(LogMeta(Rig.named("robond8"), source="import robond")),
            meta_bytes(LogMeta(p3dx, "fm", {"sigma_m": 0.08}, Grid(0.5, 3, 2, (1.0, 2.0))))]
    edits = [(b'"cols": 80', b'"cols": 1e400'), (b'"frames": 500', b'"frames": 5e300'),
             (b'"resolution_m": 0.1', b'"resolution_m": NaN'), (b'"method": "fm"', b'"method": 7'),
             (b'"version": 1', b'"version": 1.0'), (b'"sigma_m": 0.08', b'"sigma_m": -Infinity')]
    edited = [d.replace(a, b) for d in docs for a, b in edits if a in d]
    save("logmeta", docs + edited)


if __name__ == "__main__":
    main()
