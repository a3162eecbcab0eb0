"""python -m sonarbridge: sonar frames from a serial line, a simulator or a
log, streamed into the mapper; the map saved atomically as it grows.

    python -m sonarbridge --port /dev/ttyUSB0 [--baud 115200] [--protocol native]
    python -m sonarbridge --simulate [--world W.yaml] [--route R.csv] [--seed N]
    python -m sonarbridge --replay LOG
"""
from __future__ import annotations

import argparse
import itertools
import json
import logging
import math
import os
import signal
import sys
import time
from pathlib import Path
from typing import Any, BinaryIO

from . import __version__
from .bridge import Bridge
from .errors import SonarmapError
from .mapio import load_map
from .mapper import Mapper
from .protocol import decoder_for
from .rig import Rig
from .sources import PortGone, ReplaySource, SerialSource, SimulatorSource, Source, SourceError

log = logging.getLogger("sonarbridge")

DEFAULT_WORLD = "worlds/doorway.yaml"
RECONNECT_BACKOFF_S = (0.5, 1.0, 2.0, 4.0, 8.0)   # then 8 s per try
STATUS_PERIOD_S = 0.5


class Stop(Exception):
    """SIGTERM or SIGINT: save and leave."""


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="python -m sonarbridge", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    src = ap.add_argument_group("source (one of)")
    one = src.add_mutually_exclusive_group()
    one.add_argument("--port", "-p", default=os.environ.get("SONARBRIDGE_PORT"),
                     help="serial port or pyserial URL (loop://, socket://h:p, rfc2217://, spy://)"
                          " [$SONARBRIDGE_PORT]")
    one.add_argument("--simulate", action="store_true", help="run firmware_sim on a pseudo-terminal")
    one.add_argument("--replay", metavar="LOG", help="a byte log from firmware_sim --out or --record")
    src.add_argument("--baud", "-b", type=int, default=int(os.environ.get("SONARBRIDGE_BAUD", 115200)))
    src.add_argument("--protocol", default="native", choices=["native", "arcos"])
    src.add_argument("--reconnect", action="store_true",
                     help="if the port vanishes, save the map and retry with backoff (else exit 2)")
    sim = ap.add_argument_group("simulator (--simulate)")
    sim.add_argument("--world", help=f"ROS map_server YAML or PGM [default {DEFAULT_WORLD}]")
    sim.add_argument("--route", help="CSV waypoints x,y in metres [<world stem>_route.csv]")
    sim.add_argument("--seed", type=int, default=1)
    sim.add_argument("--rate", type=float, help="frames per second (default: as fast as the line takes)")
    sim.add_argument("--sim-arg", action="append", default=[], metavar="ARG",
                     help="extra firmware_sim argument, e.g. --sim-arg=--flip=0.001 (repeatable)")
    mp = ap.add_argument_group("map")
    mp.add_argument("--rig", default="paper12", help="paper12, pioneer-p3dx or RIG.toml")
    mp.add_argument("--method", default="fm", choices=["fm", "ism"])
    mp.add_argument("--resolution", type=float, default=0.1, help="metres per cell")
    mp.add_argument("--map-size", default=None, help="WxH metres [70x70, or the world's size]")
    mp.add_argument("--origin", default=None, help="X,Y of the lower-left corner [centred]")
    mp.add_argument("--out", default="map.pgm", help="map.pgm (+ .yaml, .png), written atomically")
    mp.add_argument("--save-every", type=float, default=10.0, metavar="S", help="seconds; 0: at exit only")
    run = ap.add_argument_group("run")
    run.add_argument("--record", metavar="LOG", help="store every byte read, for --replay")
    run.add_argument("--stats-json", metavar="FILE", help="counters and timings at exit")
    run.add_argument("--frames", type=int, help="stop after N frames applied")
    run.add_argument("--duration", type=float, help="stop after S seconds")
    run.add_argument("-v", "--verbose", action="count", default=0)
    run.add_argument("--traceback", action="store_true", help="show tracebacks (for developers)")
    run.add_argument("--version", action="version", version=f"sonarbridge {__version__}")
    args = ap.parse_args(argv)
    if not (args.port or args.simulate or args.replay):
        ap.error("give a source: --port DEV, --simulate or --replay LOG")
    return args


def world_path(args: argparse.Namespace) -> str:
    """The simulator's world, which must exist."""
    path = args.world or DEFAULT_WORLD
    if not Path(path).is_file():
        raise SourceError(f"world {path} not found (run from the repository, or pass --world)")
    return path


def map_geometry(args: argparse.Namespace) -> tuple[float, float, tuple[float, float]]:
    """Width, height and origin from the options, the world, or 70 m centred."""
    if args.map_size is None and args.simulate:
        world = load_map(world_path(args))
        rows, cols = world.probability.shape
        width, height = cols * world.resolution, rows * world.resolution
        origin = world.origin
    else:
        width, height = _pair(args.map_size or "70x70", "x", "--map-size")
        origin = (-width / 2, -height / 2)
    if args.origin is not None:
        origin = _pair(args.origin, ",", "--origin")
    return width, height, origin


def _pair(text: str, sep: str, name: str) -> tuple[float, float]:
    try:
        a, b = (float(v) for v in text.split(sep))
    except ValueError:
        raise SourceError(f"{name} wants two numbers separated by '{sep}', not {text!r}") from None
    if not (math.isfinite(a) and math.isfinite(b)):
        raise SourceError(f"{name}: {text!r} is not finite")
    return a, b


def rig_for_sim(name: str) -> str:
    """firmware_sim takes paper12 or a TOML path; shipped rigs are files."""
    if name == "paper12" or Path(name).is_file():
        return name
    from importlib import resources
    shipped = resources.files("sonarbridge") / "rigs" / f"{name}.toml"
    return str(shipped) if shipped.is_file() else name


def open_source(args: argparse.Namespace) -> Source:
    if args.replay:
        return ReplaySource(args.replay)
    if args.simulate:
        world = world_path(args)
        sim = ["--world", world, "--seed", str(args.seed), "--rig", rig_for_sim(args.rig)]
        if args.route:
            sim += ["--route", args.route]
        sim += ["--rate", str(args.rate)] if args.rate else ["--fast"]
        return SimulatorSource(sim + args.sim_arg)
    return SerialSource(args.port, args.baud)


class StatusLine:
    """One live line on a terminal; silent otherwise."""

    def __init__(self, bridge: Bridge) -> None:
        self.bridge = bridge
        self.on = sys.stderr.isatty()
        self.t_last = time.monotonic()
        self.n_last = 0

    def tick(self, force: bool = False) -> None:
        now = time.monotonic()
        if not self.on or (not force and now - self.t_last < STATUS_PERIOD_S):
            return
        b = self.bridge
        rate = (b.stats.updates - self.n_last) / max(now - self.t_last, 1e-9)
        recent = list(itertools.islice(reversed(b.stats.update_ns), 200))
        us = sum(recent) / len(recent) / 1e3 if recent else 0.0
        d = b.decoder.stats
        sys.stderr.write(f"\r{b.stats.updates} frames {rate:6.0f}/s | crc {d.crc_errors} "
                         f"discarded {d.bytes_discarded} gaps {d.seq_gaps} rejected "
                         f"{b.stats.rejected_inputs} | update {us:6.1f} us | "
                         f"coverage {100 * b.coverage():5.1f}%   ")
        sys.stderr.flush()
        self.t_last, self.n_last = now, b.stats.updates

    def close(self) -> None:
        if self.on:
            self.tick(force=True)
            sys.stderr.write("\n")


def save(bridge: Bridge, out: str) -> None:
    paths = bridge.mapper.save(out)
    log.info("saved %s", ", ".join(str(p) for p in paths))


def check_outputs(args: argparse.Namespace) -> None:
    """Fail at start, not after an hour of mapping, if a result cannot be
    written, and never record over the log being replayed."""
    for name, path in (("--out", args.out), ("--record", args.record),
                       ("--stats-json", args.stats_json)):
        if path is None:
            continue
        folder = Path(path).absolute().parent
        if not folder.is_dir() or not os.access(folder, os.W_OK):
            raise SourceError(f"{name} {path}: folder {folder} is missing or not writable")
    if args.record and args.replay and Path(args.record).exists() and \
            os.path.samefile(args.record, args.replay):
        raise SourceError(f"--record {args.record} is the log being replayed")


def run(args: argparse.Namespace) -> int:
    width, height, origin = map_geometry(args)
    rig = Rig.named(args.rig)
    mapper = Mapper(width, height, args.resolution, origin, rig, method=args.method)
    check_outputs(args)
    source = open_source(args)
    try:
        record: BinaryIO | None = open(args.record, "wb") if args.record else None
    except OSError:
        source.close()
        raise
    bridge = Bridge(mapper, decoder_for(args.protocol), record)
    status = StatusLine(bridge)
    t_start = t_saved = time.monotonic()
    exit_code = 0

    def on_term(signum: int, frame: Any) -> None:
        raise Stop()
    signal.signal(signal.SIGTERM, on_term)
    try:
        while not source.finished():
            try:
                bridge.feed(source.read())
            except PortGone as exc:
                save(bridge, args.out)
                if not args.reconnect or not isinstance(source, SerialSource):
                    print(f"sonarbridge: port lost: {exc}; map saved to {args.out}", file=sys.stderr)
                    exit_code = 2
                    break
                source = reconnect(args, source, exc)
            now = time.monotonic()
            status.tick()
            if args.save_every > 0 and now - t_saved >= args.save_every:
                save(bridge, args.out)
                t_saved = now
            if args.frames is not None and bridge.stats.updates >= args.frames:
                break
            if args.duration is not None and now - t_start >= args.duration:
                break
    except (KeyboardInterrupt, Stop):
        log.info("interrupted: saving the map")
    finally:
        # A second Ctrl-C or SIGTERM must not cut the last save short.
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        status.close()
        source.close()
        if record is not None:
            record.close()
        save(bridge, args.out)
        if args.stats_json:
            summary = bridge.summary()
            summary["duration_s"] = time.monotonic() - t_start
            Path(args.stats_json).write_text(json.dumps(summary, indent=2) + "\n")
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        signal.signal(signal.SIGINT, signal.default_int_handler)
    return exit_code


def reconnect(args: argparse.Namespace, old: SerialSource, why: Exception) -> SerialSource:
    old.close()
    for attempt in itertools.count():
        delay = RECONNECT_BACKOFF_S[min(attempt, len(RECONNECT_BACKOFF_S) - 1)]
        print(f"sonarbridge: {why}; retrying in {delay:.1f} s", file=sys.stderr)
        time.sleep(delay)
        try:
            return SerialSource(args.port, args.baud)
        except SourceError as exc:
            why = exc
    raise AssertionError("itertools.count() never ends")


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "calibrate":
        from . import calibrate
        return calibrate.main(argv[1:])
    args = parse_args(argv)
    logging.basicConfig(level=logging.WARNING - 10 * min(args.verbose, 2),
                        format="sonarbridge: %(message)s")
    if args.protocol == "arcos":
        print("sonarbridge: the ARCOS protocol is not implemented yet (use --protocol native)",
              file=sys.stderr)
        return 1
    try:
        return run(args)
    except (SourceError, SonarmapError, OSError, ValueError) as exc:
        if args.traceback:
            raise
        print(f"sonarbridge: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
