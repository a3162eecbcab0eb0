"""sonarbridge (or python -m sonarbridge): sonar frames from a serial line,
a simulator or a log, streamed into the mapper; the map saved atomically
as it grows.

    sonarbridge --port /dev/ttyUSB0 [--baud 115200] [--protocol native|arcos|mavlink]
    sonarbridge --simulate [--world W.yaml] [--route R.csv] [--seed N]
    sonarbridge --replay LOG
    sonarbridge show MAP.yaml [--log LOG]
    sonarbridge import FORMAT ... -o LOG
"""
from __future__ import annotations

from ._quiet_start import quiet_until_loaded

_loaded = quiet_until_loaded("sonarbridge")

import argparse  # noqa: E402  (the imports the handler covers)
import dataclasses
import importlib
import itertools
import json
import logging
import math
import os
import re
import signal
import sys
import time
from pathlib import Path
from typing import Any, BinaryIO

from . import __version__, links
from .bridge import Bridge, LineWatch, no_frame_hint
from .errors import (USER_ERRORS, OneLineParser, PortGone, SonarmapError, SourceError, UsageError,
                     non_negative_float, one_line, positive_float, positive_int)
from .logmeta import Grid, LogMeta, meta_path, read_meta, refuse_non_log, write_meta
from .mapio import load_map, map_paths
from .mapper import Mapper, check_params, resolution_arg, resolution_problem, rig_model, too_large
from .outputs import check_outputs, file_inputs, remove_stale_temps, write_atomically
from .protocol import PROTOCOLS, cut_bytes, decoder_for
from .rig import Rig
from .sources import ReplaySource, SerialSource, SimulatorSource, Source, shipped_worlds, world_file

_loaded()

log = logging.getLogger("sonarbridge")

# Subcommands beside the bridge, each a module with main(argv) -> exit code,
# dispatched before the bridge's own options are parsed.
TOOLS = {"show": "sonarbridge.show", "import": "sonarbridge.importers",
         "calibrate": "sonarbridge.calibrate"}

DEFAULT_WORLD = "doorway"
DEFAULT_RIG = "paper12"
DEFAULT_METHOD = "fm"
DEFAULT_RESOLUTION_M = 0.1
DEFAULT_MAP_SIZE = "70x70"
DEFAULT_BAUD = 115200
DEFAULT_PROTOCOL = "native"
DEFAULT_SEED = 1
RECONNECT_BACKOFF_S = (0.5, 1.0, 2.0, 4.0, 8.0)   # then 8 s per try
STATUS_PERIOD_S = 0.5
# A share of readings whose cones miss the map that says the map is in the
# wrong place (a robot at its edge loses a few; a whole cone off the map is
# more than a few metres out).
OFF_MAP_WARN_SHARE = 0.1


class Stop(Exception):
    """SIGTERM or SIGINT: save and leave."""


def _env(name: str) -> str | None:
    """An environment default; set but empty counts as unset."""
    return os.environ.get(name) or None


def build_parser() -> argparse.ArgumentParser:
    ap = OneLineParser(prog="sonarbridge", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog="tools (each with --help): sonarbridge show MAP.yaml "
                                        "[--log LOG]; sonarbridge import FORMAT ... -o LOG; "
                                        "sonarbridge calibrate LOG --rig RIG.toml -o OUT.toml")
    src = ap.add_argument_group("source (one of)")
    one = src.add_mutually_exclusive_group()
    one.add_argument("--port", "-p", default=_env("SONARBRIDGE_PORT"),
                     help="serial port or pyserial URL (loop://, socket://h:p, rfc2217://, spy://)"
                          " [default $SONARBRIDGE_PORT]")
    one.add_argument("--simulate", action="store_true", help="run firmware_sim on a pseudo-terminal")
    one.add_argument("--replay", metavar="LOG",
                     help="a byte log from firmware_sim --out or --record; its LOG.meta.json, if "
                          "there, gives rig, method and map (options given here override it)")
    src.add_argument("--baud", "-b", type=positive_int, default=None,
                     help=f"[default $SONARBRIDGE_BAUD or {DEFAULT_BAUD}]")
    src.add_argument("--protocol", choices=list(PROTOCOLS),
                     help=f"native, arcos (a Pioneer) or mavlink (ArduPilot, PX4) "
                          f"[default: a replayed log's, else {DEFAULT_PROTOCOL}]")
    src.add_argument("--reconnect", action="store_true",
                     help="if the port vanishes, save the map and retry with backoff (else exit 2)")
    sim = ap.add_argument_group("simulator (--simulate)")
    sim.add_argument("--world", help=f"a shipped world ({', '.join(shipped_worlds())}) or a "
                                     f"map_server W.yaml (or W.pgm with W.yaml beside it) "
                                     f"[default {DEFAULT_WORLD}]")
    sim.add_argument("--route", help="CSV waypoints x,y in metres [default <world>_route.csv]")
    sim.add_argument("--seed", type=int, help=f"[default {DEFAULT_SEED}]")
    sim.add_argument("--rate", type=positive_float,
                     help="frames per second [default: as fast as the line takes]")
    sim.add_argument("--sim-arg", action="append", default=[], metavar="ARG",
                     help="extra firmware_sim argument, e.g. --sim-arg=--flip=0.001 (repeatable);"
                          " with --protocol arcos|mavlink, sonarbridge.vehicles takes --flip, --drop,"
                          " --v1, --odometry itself")
    mp = ap.add_argument_group("map")
    mp.add_argument("--rig", help=f"paper12, pioneer-p3dx, pioneer-p3at, robond8 or RIG.toml "
                                   f"[default {DEFAULT_RIG}; with --protocol mavlink, derived from "
                                   f"the vehicle]")
    mp.add_argument("--method", choices=["fm", "ism"],
                    help=f"fm: forward model, ism: inverse model [default {DEFAULT_METHOD}]")
    mp.add_argument("--resolution", type=resolution_arg, metavar="M",
                    help=f"metres per cell [default {DEFAULT_RESOLUTION_M}]")
    mp.add_argument("--map-size", metavar="WxH",
                    help=f"metres [default: the world's size, else {DEFAULT_MAP_SIZE}]")
    mp.add_argument("--origin", metavar="X,Y",
                    help="metres, the lower-left corner [default: the world's, else the map "
                         "centred on 0,0]")
    mp.add_argument("--out", default="map.pgm",
                    help="map.pgm (+ .yaml, .png), written atomically; a folder gets map.pgm "
                         "[default %(default)s]")
    mp.add_argument("--save-every", type=non_negative_float, default=10.0, metavar="S",
                    help="seconds; 0: at exit only [default %(default)s]")
    mp.add_argument("--view", action="store_true",
                    help="show the map growing in a window (needs matplotlib: "
                         "pip install 'sonarbridge[view]')")
    run = ap.add_argument_group("run")
    run.add_argument("--record", metavar="LOG",
                     help="store every byte read, for --replay, and LOG.meta.json beside it")
    run.add_argument("--stats-json", metavar="FILE", help="counters and timings at exit")
    run.add_argument("--frames", type=positive_int, metavar="N", help="stop after N frames applied")
    run.add_argument("--duration", type=positive_float, metavar="S", help="stop after S seconds")
    run.add_argument("-v", "--verbose", action="count", default=0)
    run.add_argument("--traceback", action="store_true", help="show tracebacks (for developers)")
    run.add_argument("--version", action="version", version=f"sonarbridge {__version__}")
    return ap


_NEGATIVE_VALUE = re.compile(r"^-(\d|\.\d)")


def join_negative_values(ap: argparse.ArgumentParser, argv: list[str]) -> list[str]:
    """``--origin -5,-15`` as ``--origin=-5,-15``: argparse takes a value
    that starts with '-' for an option unless it is one plain number."""
    takes_value = {opt for action in ap._actions if action.nargs != 0
                   for opt in action.option_strings}
    out: list[str] = []
    i = 0
    while i < len(argv):
        if argv[i] in takes_value and i + 1 < len(argv) and _NEGATIVE_VALUE.match(argv[i + 1]):
            out.append(f"{argv[i]}={argv[i + 1]}")
            i += 2
        else:
            out.append(argv[i])
            i += 1
    return out


# Options of one source only (README, "Connecting a robot"): given with
# another they would be ignored in silence. (attribute, option, source)
SOURCE_ONLY = (("baud", "--baud", "port"), ("reconnect", "--reconnect", "port"),
               ("world", "--world", "simulate"), ("route", "--route", "simulate"),
               ("seed", "--seed", "simulate"), ("rate", "--rate", "simulate"),
               ("sim_arg", "--sim-arg", "simulate"))


# firmware_sim options the bridge sets itself (open_source): one given again
# through --sim-arg would override it in silence. (option, what to give)
BRIDGE_SETS = {"--world": "--world", "--route": "--route", "--seed": "--seed", "--rig": "--rig",
               "--rate": "--rate", "--fast": "no --rate (as fast as the line takes)",
               "--pty": None, "--port": None}


def refuse_sim_args_the_bridge_sets(sim_args: list[str]) -> None:
    for arg in sim_args:
        word = arg.split("=", 1)[0]
        # firmware_sim's getopt_long takes a unique prefix as the option
        owned = [name for name in BRIDGE_SETS if len(word) > 2 and name.startswith(word)]
        if owned:
            name = owned[0]
            give = BRIDGE_SETS[name]
            raise UsageError(f"--sim-arg={arg}: the bridge sets firmware_sim's {name} itself"
                             + (f"; give {give}" if give else " (it reads it on its own pseudo-terminal)"))


def source_of(args: argparse.Namespace) -> str:
    """replay, simulate or port (an explicit --replay or --simulate beats
    a $SONARBRIDGE_PORT default)."""
    return "replay" if args.replay else "simulate" if args.simulate else "port"


def refuse_other_sources_options(args: argparse.Namespace) -> None:
    source = source_of(args)
    stray = [f"{option} (--{owner} only)" for attr, option, owner in SOURCE_ONLY
             if owner != source and getattr(args, attr) not in (None, False, [])]
    if stray:
        raise UsageError(f"not options of --{source}: {', '.join(stray)}")


def parse_args(argv: list[str]) -> argparse.Namespace:
    """The bridge's options; UsageError for a bad environment default or an
    option of another source."""
    ap = build_parser()
    args = ap.parse_args(join_negative_values(ap, argv))
    if args.port or args.simulate or args.replay:
        refuse_other_sources_options(args)
    refuse_sim_args_the_bridge_sets(args.sim_arg)
    if args.seed is None:
        args.seed = DEFAULT_SEED
    if args.baud is None:
        env = _env("SONARBRIDGE_BAUD")
        try:
            args.baud = positive_int(env) if env else DEFAULT_BAUD
        except argparse.ArgumentTypeError:
            raise UsageError(f"$SONARBRIDGE_BAUD={env!r} is not a baud rate (a whole number "
                             f"such as 115200)") from None
    if not (args.port or args.simulate or args.replay):
        ap.error("give a source: --port DEV, --simulate or --replay LOG")
    if args.simulate and args.world is None:
        args.world = DEFAULT_WORLD
    for name in ("out", "record", "stats_json", "replay", "rig", "route"):
        if getattr(args, name, None) == "":
            raise UsageError(f"--{name.replace('_', '-')} is empty: give a file name")
    return args


def _pair(text: str, sep: str, name: str) -> tuple[float, float]:
    try:
        a, b = (float(v) for v in text.split(sep))
    except ValueError:
        raise UsageError(f"{name} wants two numbers separated by '{sep}', not {text!r}") from None
    if not (math.isfinite(a) and math.isfinite(b)):
        raise UsageError(f"{name}: {text!r} is not finite")
    return a, b


def plan_map(args: argparse.Namespace) -> tuple[LogMeta, LogMeta | None]:
    """What the map will be: each setting from its option, else a replayed
    log's metadata, else the simulator's world, else the default. Returns
    it with the replayed log's metadata (None if there is none)."""
    recorded = read_meta(args.replay) if args.replay else None
    protocol = args.protocol or (recorded.protocol if recorded else DEFAULT_PROTOCOL)
    rec_grid = recorded.grid if recorded else None
    # MAVLink without --rig learns the rig from the vehicle, once the port is open (run()).
    derive = recorded is None and links.derives_rig(protocol, args.rig)
    rig = Rig.named(args.rig) if args.rig else (
        recorded.rig if recorded else None if derive else Rig.paper12())
    method = args.method or (recorded.method if recorded else None) or DEFAULT_METHOD
    # A recording's exact parameters, then an explicit --rig's [model] (e.g.
    # a calibrated sigma_m): options given at replay override the recording,
    # and the recorded rig carries no [model] (docs/protocol.md).
    recorded_params = recorded.params if recorded is not None and recorded.method == method else {}
    if recorded_params:
        check_params(method, recorded_params, f"{meta_path(args.replay)} params")
    params = {**recorded_params,
              **(rig_model(rig, method, f"--rig {args.rig}") if args.rig and rig is not None else {})}
    resolution = args.resolution or (rec_grid.resolution_m if rec_grid else DEFAULT_RESOLUTION_M)
    why = None if args.resolution else resolution_problem(resolution)   # --resolution's type checks it
    if why is not None:
        raise UsageError(f"{meta_path(args.replay)}: its resolution {why}")
    known: tuple[float, float, tuple[float, float]] | None = None
    if rec_grid is not None:
        known = rec_grid.width_m, rec_grid.height_m, rec_grid.origin
    elif args.simulate:
        world = load_map(world_file(args.world))
        why = resolution_problem(world.resolution)     # the simulator's grid is the library's
        if why is not None:
            raise UsageError(f"--world {args.world}: its resolution {why}")
        rows, cols = world.probability.shape
        known = cols * world.resolution, rows * world.resolution, world.origin
    if args.map_size is not None:
        width, height = _pair(args.map_size, "x", "--map-size")
    elif known is not None:
        width, height = known[:2]
    else:
        width, height = _pair(DEFAULT_MAP_SIZE, "x", "--map-size")
    if args.origin is not None:
        origin = _pair(args.origin, ",", "--origin")
    else:
        origin = known[2] if known is not None else (-width / 2, -height / 2)
    if not (width > 0 and height > 0):
        raise UsageError(f"--map-size {args.map_size}: width and height must be positive")
    why = too_large(width, height, resolution, hint="give a coarser --resolution or a smaller --map-size")
    if why is not None:
        raise UsageError(why)
    cols, rows = round(width / resolution), round(height / resolution)
    frames = args.frames if args.frames is not None else (recorded.frames if recorded else None)
    source = source_of(args)
    return LogMeta(rig, method, params, Grid(resolution, cols, rows, origin), protocol,
                   frames, source), recorded




def open_source(args: argparse.Namespace) -> Source:
    if args.replay:
        return ReplaySource(args.replay)
    if args.simulate:
        sim = ["--world", world_file(args.world), "--seed", str(args.seed),
               "--rig", Rig.file_of(args.rig or DEFAULT_RIG)]
        if args.route:
            sim += ["--route", args.route]
        sim += ["--rate", str(args.rate)] if args.rate else ["--fast"]
        if (args.protocol or DEFAULT_PROTOCOL) != "native":
            # A Pioneer or an autopilot around firmware_sim (sonarbridge.vehicles).
            from .vehicles import vehicle_executable
            return SimulatorSource(["--protocol", args.protocol, *sim, *args.sim_arg],
                                   executable=vehicle_executable())
        return SimulatorSource(sim + args.sim_arg)
    return SerialSource(args.port, args.baud)


class StatusLine:
    """One live line on a terminal; silent otherwise. Messages go through
    say(), which clears the line first, so they never run into it."""

    def __init__(self, bridge: Bridge, watch: LineWatch | None = None) -> None:
        self.bridge = bridge
        self.watch = watch
        self.on = sys.stderr.isatty()
        self.t_last = time.monotonic()
        self.n_last = 0
        self.shown = 0   # characters of the line on screen

    def tick(self, force: bool = False) -> None:
        now = time.monotonic()
        if not self.on or (not force and now - self.t_last < STATUS_PERIOD_S):
            return
        b = self.bridge
        rate = (b.stats.updates - self.n_last) / max(now - self.t_last, 1e-9)
        recent = list(itertools.islice(reversed(b.stats.update_ns), 200))
        us = sum(recent) / len(recent) / 1e3 if recent else 0.0
        d = b.decoder.stats
        text = (f"{b.stats.updates} frames {rate:6.0f}/s | crc {d.crc_errors} "
                f"discarded {d.bytes_discarded} gaps {d.seq_gaps} rejected "
                f"{b.stats.rejected_inputs} | update {us:6.1f} us | "
                f"coverage {100 * b.coverage():5.1f}%")
        hint = self.watch.no_frame() if self.watch is not None else None
        if hint is not None:
            text += f" | {hint}"
        sys.stderr.write("\r" + text.ljust(self.shown))
        sys.stderr.flush()
        self.shown = len(text)
        self.t_last, self.n_last = now, b.stats.updates

    def clear(self) -> None:
        if self.shown:
            sys.stderr.write("\r" + " " * self.shown + "\r")
            self.shown = 0

    def close(self) -> None:
        if self.on:
            self.tick(force=True)
            sys.stderr.write("\n")
            self.shown = 0


class _Say(logging.Handler):
    """Log records on stderr, after the status line is cleared."""

    def __init__(self) -> None:
        super().__init__()
        self.status: StatusLine | None = None
        self.setFormatter(logging.Formatter("sonarbridge: %(message)s"))

    def emit(self, record: logging.LogRecord) -> None:
        if self.status is not None:
            self.status.clear()
        sys.stderr.write(self.format(record) + "\n")
        sys.stderr.flush()


SAY = _Say()


def say(message: str) -> None:
    """A message for the user, one line, never glued to the status line."""
    log.error(message)


def save(bridge: Bridge, out: str) -> bool:
    """Writes the map, unless nothing is in it yet: a run that mapped
    nothing must not replace an earlier map of the same name."""
    if not bridge.mapped():
        return False
    paths = bridge.mapper.save(out)
    log.info("saved %s", ", ".join(str(p) for p in paths))
    return True


def save_or_say(bridge: Bridge, out: str, said: set[str]) -> bool:
    """A save while mapping. A full disk or a read-only folder is said once
    per reason; the previous map stays whole (saves are atomic), mapping
    goes on and the next save tries again. True if the map was written."""
    try:
        return save(bridge, out)
    except OSError as exc:
        why = (f"cannot save the map to {exc.filename or map_paths(out)[0]}: "
               f"{exc.strerror or exc}; the "
               f"previous map is kept, mapping goes on")
        if why not in said:
            said.add(why)
            say(why)
        return False


def check_paths(args: argparse.Namespace, derives_rig: bool) -> None:
    """Fail at start, not after an hour of mapping, if a result cannot be
    written, and never write over an input (a log, its sidecar, the rig,
    the world, the route)."""
    outputs = [(f"--out {args.out}", p) for p in map_paths(args.out)]
    if args.record:
        outputs += [(f"--record {args.record}", Path(args.record)),
                    (f"--record {args.record}: its sidecar", meta_path(args.record))]
    if args.stats_json:
        outputs.append((f"--stats-json {args.stats_json}", Path(args.stats_json)))
    if derives_rig:
        outputs.append(("the derived rig", links.rig_path_beside(args.out)))
    world = [(f"--world {args.world}", p)
             for p in (map_paths(world_file(args.world))[:2] if args.simulate else ())]
    check_outputs(outputs, file_inputs([
        (f"--replay {args.replay}", args.replay),
        (f"the sidecar of --replay {args.replay}", args.replay and meta_path(args.replay)),
        (f"--rig {args.rig}", args.rig), (f"--route {args.route}", args.route), *world]))
    if args.record:
        refuse_non_log(f"--record {args.record}", args.record)


def what_happened(args: argparse.Namespace, bridge: Bridge, source_name: str, cut: int) -> str | None:
    """Why a run mapped nothing, in one line; None if it mapped something.
    `cut`: bytes of a frame cut short at the end of a log."""
    b, d = bridge.stats, bridge.decoder.stats
    if bridge.mapped():
        return None
    if b.updates > 0:
        m, ms = bridge.mapper, bridge.mapper.stats
        if ms.readings == 0:
            return (f"the {b.updates} frames applied carried no reading the mapper took (the motion gate "
                    f"skipped {ms.stationary}): nothing mapped")
        if ms.empty_cones == ms.readings:
            rows, cols = m.shape
            x, y, _ = bridge.last_frame.pose if bridge.last_frame is not None else (math.nan,) * 3
            return (f"none of the {b.updates} frames' cones falls on the map ({cols * m.resolution:g} m x "
                    f"{rows * m.resolution:g} m from ({m.origin[0]:g}, {m.origin[1]:g})), the robot was last "
                    f"at ({x:.1f}, {y:.1f}): give --origin and --map-size that hold its route")
        return (f"the {ms.readings} readings of {b.updates} frames moved no cell of the map "
                f"({ms.no_echo} no echo, {ms.underflow} beyond the model, {ms.empty_cones} off the map): "
                f"nothing mapped")
    if b.bytes_read == 0:
        return f"{source_name}: no bytes read" + (" (the log is empty)" if args.replay else "")
    if d.frames_ok == 0:
        settings = "--baud or --protocol" if args.port else "--protocol"
        name = bridge.decoder.name
        hint = no_frame_hint(d, settings) or \
            f"not a{'n' * (name[0] in 'aeiou')} {name} frame stream? (wrong {settings}?)"
        return (f"{source_name}: no {name} frame in {b.bytes_read} "
                f"byte{'s' * (b.bytes_read != 1)} ({d.damage(cut) or 'no frame start'}): {hint}")
    if b.rejected_inputs == 0 and b.skipped_no_pose > 0:
        return f"{b.skipped_no_pose} of {d.frames_ok} frames carry no valid pose: nothing mapped"
    return f"{b.rejected_inputs} of {d.frames_ok} frames rejected: {main_rejection(bridge)}"


def main_rejection(bridge: Bridge) -> str:
    why, _ = max(bridge.rejections.items(), key=lambda kv: kv[1], default=("?", 0))
    return why


def run(args: argparse.Namespace) -> int:
    plan, recorded = plan_map(args)
    if recorded is not None:
        log.info("%s: map, rig and parameters from %s", args.replay, meta_path(args.replay))
    check_paths(args, plan.rig is None)
    if remove_stale_temps(map_paths(args.out)):
        log.info("removed the temporaries of an interrupted save beside %s", map_paths(args.out)[0])
    source = open_source(args)
    source_name = args.replay or ("the line from firmware_sim" if args.simulate else args.port)
    heard = b""
    try:
        if plan.rig is None:
            rig, heard = links.derive_and_save_rig(source, args.out)
            plan = dataclasses.replace(plan, rig=rig)
        mapper = plan.mapper()
        decoder = decoder_for(plan.protocol, plan.rig)
        record: BinaryIO | None = None
        if args.record:
            # The parameters as the mapper holds them, not the options:
            # a replay under other library defaults gets the same map.
            earlier = meta_path(args.record)
            earlier_bytes = earlier.read_bytes() if earlier.is_file() else None
            sidecar = write_meta(args.record, LogMeta.of(mapper, plan.protocol, plan.frames,
                                                         plan.source))
            try:
                record = open(args.record, "wb")
            except OSError:
                # The log is untouched: its sidecar goes back to what it was.
                try:
                    if earlier_bytes is None:
                        sidecar.unlink(missing_ok=True)
                    else:
                        write_atomically({sidecar: earlier_bytes})
                except OSError:
                    pass
                raise
    except BaseException:
        source.close()
        raise
    view = open_view(plan) if args.view else None
    bridge = Bridge(mapper, decoder, record)
    talker = links.talker(decoder, source)
    bridge.feed(heard, limit=plan.frames)
    watch = LineWatch(bridge, None if args.replay else
                      "--baud or --protocol" if args.port else "--protocol")
    status = StatusLine(bridge, watch)
    save_errors: set[str] = set()
    SAY.status = status
    t_start = t_saved = time.monotonic()
    exit_code = 0
    interrupted = False

    def on_term(signum: int, frame: Any) -> None:
        raise Stop()
    signal.signal(signal.SIGTERM, on_term)
    try:
        while not source.finished():
            try:
                talker.poll(time.monotonic())
                bridge.feed(source.read(), limit=plan.frames)
            except PortGone as exc:
                saved = save_or_say(bridge, args.out, save_errors)
                if not args.reconnect or not isinstance(source, SerialSource):
                    say(f"port lost: {exc}; " + (f"map saved to {map_paths(args.out)[0]}" if saved
                                                 else "nothing mapped, no map written"))
                    exit_code = 2
                    break
                source = reconnect(args, source, exc)
                talker = links.talker(links.restarted(decoder), source)
            now = time.monotonic()
            for message in watch.check(now):
                log.warning(message)
            status.tick()
            if view is not None:
                view.update(bridge)
            if args.save_every > 0 and now - t_saved >= args.save_every:
                save_or_say(bridge, args.out, save_errors)
                t_saved = now
            if plan.frames is not None and bridge.stats.updates >= plan.frames:
                break
            if args.duration is not None and now - t_start >= args.duration:
                break
    except (KeyboardInterrupt, Stop):
        interrupted = True
        log.info("interrupted: saving the map")
    finally:
        # A second Ctrl-C or SIGTERM must not cut the last save short.
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        status.close()
        SAY.status = None
        talker.close()   # e.g. ARCOS CLOSE, on exit and on Ctrl-C
        source.close()
        if record is not None:
            record.close()
        try:
            save(bridge, args.out)
        except OSError as exc:
            earlier = all(p.is_file() for p in map_paths(args.out)[:2])
            say(f"cannot save the map to {exc.filename or map_paths(args.out)[0]}: "
                f"{exc.strerror or exc}"
                + ("; an earlier save of it is there" if earlier else ""))
            exit_code = exit_code or 1
        if args.stats_json:
            summary = bridge.summary()
            summary["duration_s"] = time.monotonic() - t_start
            try:
                write_atomically({Path(args.stats_json):
                                  (json.dumps(summary, indent=2) + "\n").encode()})
            except OSError as exc:
                say(f"cannot write --stats-json {exc.filename}: {exc.strerror or exc}")
                exit_code = exit_code or 1
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        signal.signal(signal.SIGINT, signal.default_int_handler)
    if view is not None:
        view.update(bridge, force=True)
        view.close(hold=not interrupted)
    # Bytes left undecoded count as a cut frame only where the log ran out,
    # not where --frames or --duration stopped the reading.
    cut = cut_bytes(bridge.decoder) if args.replay and source.finished() else 0
    failure = what_happened(args, bridge, source_name, cut)
    if failure is not None:
        if exit_code == 0:   # a lost port has said so already
            say(failure + "; no map written")
        return exit_code or 1
    # A log's damage as calibrate and --real-log say it; a line's losses (not
    # its discarded bytes: attaching mid-frame is normal) with their causes.
    damage = bridge.decoder.stats.damage(cut)
    if args.replay and damage is not None:
        log.warning(f"log {args.replay} is damaged ({damage}); mapped its intact frames")
    elif not args.replay and watch.lost() is not None:
        log.warning(watch.lost())
    ms = bridge.mapper.stats
    if ms.empty_cones > OFF_MAP_WARN_SHARE * ms.readings:
        log.warning(f"{ms.empty_cones} of {ms.readings} readings fell wholly off the map: give --origin "
                    f"and --map-size that hold the route")
    if bridge.stats.rejected_inputs:
        log.warning("%d of %d frames rejected: %s", bridge.stats.rejected_inputs,
                    bridge.decoder.stats.frames_ok, main_rejection(bridge))
    if args.replay and plan.frames is not None and bridge.stats.updates < plan.frames and not interrupted:
        log.warning("the log ended after %d frames applied, fewer than %s %d", bridge.stats.updates,
                    "--frames" if args.frames is not None else "the recording's", plan.frames)
    if exit_code == 0:
        log.info("%d frames mapped into %s", bridge.stats.updates, map_paths(args.out)[0])
    return exit_code


def open_view(plan: LogMeta) -> Any:
    from .view import LiveView
    return LiveView(plan)


def reconnect(args: argparse.Namespace, old: SerialSource, why: Exception) -> SerialSource:
    old.close()
    for attempt in itertools.count():
        delay = RECONNECT_BACKOFF_S[min(attempt, len(RECONNECT_BACKOFF_S) - 1)]
        say(f"{why}; retrying in {delay:.1f} s")
        time.sleep(delay)
        try:
            return SerialSource(args.port, args.baud)
        except SourceError as exc:
            why = exc
    raise AssertionError("itertools.count() never ends")


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv and argv[0] in TOOLS:
        try:
            return int(importlib.import_module(TOOLS[argv[0]]).main(argv[1:]))
        except KeyboardInterrupt:
            sys.stderr.write(f"sonarbridge {argv[0]}: interrupted\n")
            return 130
    logging.getLogger().handlers[:] = [SAY]
    developer = "--traceback" in argv
    try:
        args = parse_args(argv)
        logging.getLogger().setLevel(logging.WARNING - 10 * min(args.verbose, 2))
        return run(args)
    except KeyboardInterrupt:   # before the run loop: nothing to save
        say("interrupted before mapping began: nothing written")
        return 130
    except USER_ERRORS as exc:
        if developer:
            raise
        say(one_line(exc))
        return 1


if __name__ == "__main__":
    sys.exit(main())
