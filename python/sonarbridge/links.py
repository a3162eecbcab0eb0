"""What the CLI needs of robots' own protocols: the rig a MAVLink vehicle
describes when no --rig is given, the robot simulator for --simulate,
and the talk back to the robot (handshakes, keep-alives, goodbyes)."""
from __future__ import annotations

import sys
from pathlib import Path

from .mavlink import derive_rig, rig_toml
from .protocol import Decoder, Talker
from .rig import Rig
from .errors import InputError, SourceError
from .outputs import write_atomically
from .sources import Source

DERIVE_TIMEOUT_S = 20.0


def derives_rig(protocol: str, rig: str | None) -> bool:
    """MAVLink without --rig: the vehicle says what it carries."""
    return protocol == "mavlink" and rig is None


def rig_path_beside(out: str) -> Path:
    """map.pgm -> map.rig.toml"""
    p = Path(out)
    return p.with_name(p.stem + ".rig.toml")


def derive_and_save_rig(source: Source, out: str) -> tuple[Rig, bytes]:
    """Listens to the vehicle for its range sensors, prints the rig (TOML
    on stdout) and saves it beside the map. Returns the rig and the bytes
    heard meanwhile, which the bridge then maps."""
    try:
        rig, heard = derive_rig(source, getattr(source, "write", None), timeout_s=DERIVE_TIMEOUT_S)
    except InputError as exc:
        raise SourceError(f"{exc} within {DERIVE_TIMEOUT_S:.0f} s (is the vehicle streaming to this "
                          f"port, e.g. ArduPilot SERIALn_PROTOCOL=2 and RNGFNDn_ set up?); "
                          f"or give --rig RIG.toml") from None
    text = rig_toml(rig)
    path = rig_path_beside(out)
    write_atomically({path: text.encode()})
    sys.stdout.write(text)
    sys.stdout.flush()
    print(f"sonarbridge: rig of {len(rig)} sensors derived from the vehicle, saved to {path} "
          f"(edit the mount positions and pass it with --rig)", file=sys.stderr)
    return rig, heard


def talker(decoder: Decoder, source: Source) -> Talker:
    """The decoder's bytes to the source's line; none to a replayed log."""
    return Talker(decoder, getattr(source, "write", None))


def restarted(decoder: Decoder) -> Decoder:
    """The decoder after a reconnect: its talk starts over (a new ARCOS
    handshake, new stream requests); its counters and pose carry on."""
    restart = getattr(decoder, "restart", None)
    if restart is not None:
        restart()
    return decoder
