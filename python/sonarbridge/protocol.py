"""Wire protocols: bytes from a serial line in, frames out.

``NativeDecoder`` reads sonarmap's own frames (docs/protocol.md), in pure
Python with ``struct`` and ``binascii.crc_hqx`` (which is CRC-16/CCITT-FALSE
with init 0xFFFF), so the host needs no compiled code to read the wire.
Robots' own protocols plug in as further ``Decoder`` classes: Pioneer
ARCOS (arcos.py) and MAVLink (mavlink.py). Each turns its messages into
the same ``Frame``, so the bridge and the mapper never see a protocol.
"""
from __future__ import annotations

import binascii
import math
import struct
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Callable, ClassVar, Protocol

if TYPE_CHECKING:
    from .rig import Rig

from ._sonarmap import lib
from .errors import InputError, plural

VERSION: int = lib.SM_FRAME_VERSION
MAX_SENSORS: int = lib.SM_FRAME_MAX_SENSORS
HEADER_BYTES: int = lib.SM_FRAME_HEADER_BYTES
MAX_BYTES: int = lib.SM_FRAME_MAX_BYTES
NO_ECHO_MM: int = lib.SM_FRAME_NO_ECHO_MM
FLAG_POSE_VALID: int = lib.SM_FRAME_FLAG_POSE_VALID
FLAG_SIMULATED: int = lib.SM_FRAME_FLAG_SIMULATED
FLAG_ODOM_RESET: int = lib.SM_FRAME_FLAG_ODOM_RESET
SYNC = bytes((lib.SM_FRAME_SYNC0, lib.SM_FRAME_SYNC1))

_HEAD = struct.Struct("<BBBBIQiii")  # version, length, n, flags, seq, t, x, y, theta
_RANGES = [struct.Struct(f"<{n}H") for n in range(MAX_SENSORS + 1)]


@dataclass(frozen=True, slots=True)
class Frame:
    """One firing of the ring: a pose, a time and a reading per sensor that
    fired (integers as on the wire, as in ``sm_frame``)."""

    seq: int
    timestamp_us: int
    x_mm: int
    y_mm: int
    theta_urad: int
    flags: int
    range_mm: tuple[int, ...]
    # Rig sensor of each range, for protocols that report only the sonars
    # that fired (ARCOS, MAVLink); None: one range per rig sensor, in order.
    sensors: tuple[int, ...] | None = None

    @property
    def pose(self) -> tuple[float, float, float]:
        """(x_m, y_m, theta_rad)."""
        return self.x_mm * 1e-3, self.y_mm * 1e-3, self.theta_urad * 1e-6

    @property
    def ranges_m(self) -> list[float]:
        """Metres; no echo is +inf."""
        return [math.inf if r == NO_ECHO_MM else r * 1e-3 for r in self.range_mm]

    @property
    def pose_valid(self) -> bool:
        return bool(self.flags & FLAG_POSE_VALID)


def encode(frame: Frame) -> bytes:
    """The frame's bytes, sync to CRC."""
    n = len(frame.range_mm)
    if not 1 <= n <= MAX_SENSORS:
        raise ValueError(f"a frame carries 1..{MAX_SENSORS} ranges, not {n}")
    size = HEADER_BYTES + 2 * n + 2
    body = _HEAD.pack(VERSION, size, n, frame.flags, frame.seq & 0xFFFFFFFF,
                      frame.timestamp_us, frame.x_mm, frame.y_mm, frame.theta_urad)
    body += _RANGES[n].pack(*frame.range_mm)
    return SYNC + body + struct.pack("<H", binascii.crc_hqx(body, 0xFFFF))


@dataclass
class DecoderStats:
    frames_ok: int = 0
    crc_errors: int = 0
    bad_headers: int = 0
    bytes_discarded: int = 0
    seq_gaps: int = 0
    seq_lost: int = 0

    def damage(self, cut_bytes: int = 0) -> str | None:
        """What the decoder threw away, in one phrase ("3 CRC errors, 1 bad
        header, 57 bytes discarded, ..."), or None if nothing: every command
        that reads a log says it in these words. `cut_bytes`: bytes left
        undecoded at the end of the input (a log cut mid-frame)."""
        parts = [plural(self.crc_errors, "CRC error") * bool(self.crc_errors),
                 plural(self.bad_headers, "bad header") * bool(self.bad_headers),
                 f"{plural(self.bytes_discarded, 'byte')} discarded" * bool(self.bytes_discarded),
                 f"{plural(self.seq_lost, 'frame')} lost in {plural(self.seq_gaps, 'sequence gap')}"
                 * bool(self.seq_lost),
                 f"{plural(cut_bytes, 'byte')} of a cut frame at the end" * bool(cut_bytes)]
        said = [p for p in parts if p]
        return ", ".join(said) if said else None


# What a protocol's check says of a whole candidate packet (scan_packets).
TAKEN, BAD_HEADER, BAD_CHECK, WAIT = range(4)


def scan_packets(buf: bytearray, stats: DecoderStats, starts: tuple[bytes, ...],
                 measure: Callable[[bytearray, int, int], int | None],
                 check: Callable[[bytearray, int, int, int], int]) -> None:
    """The resync loop of every byte-stream protocol; consumes from ``buf``
    every byte decided on and keeps the rest for the next call.

    ``starts``: the markers a packet may begin with. ``measure(buf, pos,
    end)``: the packet's size from its header, 0 for a header that cannot
    be, None while too few bytes are in. ``check(buf, pos, size, end)`` on
    a whole candidate: TAKEN (delivered), BAD_HEADER or BAD_CHECK (counted;
    the scan goes on from the byte after the false start, as a real packet
    may begin inside the claimed length), or WAIT for more bytes.
    ``stats.bytes_discarded`` counts every byte outside a taken packet."""
    pos, end = 0, len(buf)
    while True:
        if not any(buf.startswith(m, pos) for m in starts):
            found = [i for i in (buf.find(m, pos) for m in starts) if i >= 0]
            if not found:
                # Keep a trailing first marker byte: its partner may follow.
                keep = end - 1 if end > pos and any(len(m) > 1 and buf[end - 1] == m[0]
                                                    for m in starts) else end
                stats.bytes_discarded += keep - pos
                pos = keep
                break
            stats.bytes_discarded += min(found) - pos
            pos = min(found)
        size = measure(buf, pos, end)
        if size is None or size and end - pos < size:
            break
        verdict = check(buf, pos, size, end) if size else BAD_HEADER
        if verdict == WAIT:
            break
        if verdict == TAKEN:
            pos += size
            continue
        if verdict == BAD_CHECK:
            stats.crc_errors += 1
        else:
            stats.bad_headers += 1
        stats.bytes_discarded += 1
        pos += 1
    del buf[:pos]


class Decoder(Protocol):
    """What the bridge needs of a protocol: bytes in, frames out, counters.
    A protocol that talks back (a handshake, keep-alives, stream requests)
    also has ``poll(now_s) -> bytes`` (what to send now) and ``close() ->
    bytes`` (what to send before hanging up); see ``talker``."""

    name: ClassVar[str]
    stats: DecoderStats

    def feed(self, data: bytes) -> list[Frame]: ...


@dataclass
class NativeDecoder:
    """Incremental decoder of native packets: any chunking in, frames out.
    After a bad packet it rescans from the byte after the false start."""

    name: ClassVar[str] = "native"
    stats: DecoderStats = field(default_factory=DecoderStats)
    _buf: bytearray = field(default_factory=bytearray, repr=False)
    _last_seq: int | None = field(default=None, repr=False)

    _frames: list[Frame] = field(default_factory=list, repr=False)   # taken by this feed

    def feed(self, data: bytes) -> list[Frame]:
        self._buf += data
        scan_packets(self._buf, self.stats, (SYNC,), self._measure, self._check)
        out, self._frames = self._frames, []
        return out

    @staticmethod
    def _measure(buf: bytearray, pos: int, end: int) -> int | None:
        if end - pos < 5:
            return None
        version, size, n = buf[pos + 2], buf[pos + 3], buf[pos + 4]
        ok = version == VERSION and 1 <= n <= MAX_SENSORS and size == HEADER_BYTES + 2 * n + 2
        return size if ok else 0

    def _check(self, buf: bytearray, pos: int, size: int, end: int) -> int:
        crc = buf[pos + size - 2] | (buf[pos + size - 1] << 8)
        if binascii.crc_hqx(buf[pos + 2:pos + size - 2], 0xFFFF) != crc:
            return BAD_CHECK
        _, _, n, flags, seq, t, x, y, th = _HEAD.unpack_from(buf, pos + 2)
        self._frames.append(Frame(seq, t, x, y, th, flags, _RANGES[n].unpack_from(buf, pos + HEADER_BYTES)))
        stats = self.stats
        if self._last_seq is not None and seq != (self._last_seq + 1) & 0xFFFFFFFF:
            stats.seq_gaps += 1
            jump = (seq - self._last_seq - 1) & 0xFFFFFFFF
            if jump < 0x80000000:
                stats.seq_lost += jump
        self._last_seq = seq
        stats.frames_ok += 1
        return TAKEN


def cut_bytes(decoder: Decoder) -> int:
    """Bytes `decoder` (any protocol's) holds undecoded: at the end of a
    log, a frame cut short (DecoderStats.damage's cut_bytes)."""
    return len(getattr(decoder, "_buf", b""))


def decode_log(data: bytes) -> tuple[list[Frame], str | None]:
    """Every frame of a whole native log, and DecoderStats.damage of it
    (None for an intact log)."""
    dec = NativeDecoder()
    frames = dec.feed(data)
    return frames, dec.stats.damage(cut_bytes(dec))


def _native(rig: "Rig | None") -> Decoder:
    return NativeDecoder()


def _arcos(rig: "Rig | None") -> Decoder:
    from .arcos import ArcosDecoder
    return ArcosDecoder.for_rig(rig)


def _mavlink(rig: "Rig | None") -> Decoder:
    from .mavlink import MavlinkDecoder
    return MavlinkDecoder.for_rig(rig)


DECODERS: dict[str, Callable[["Rig | None"], Decoder]] = {
    "native": _native, "arcos": _arcos, "mavlink": _mavlink}
PROTOCOLS = tuple(DECODERS)


def decoder_for(name: str, rig: "Rig | None" = None) -> Decoder:
    """A fresh decoder for a protocol name (``native``, ``arcos``,
    ``mavlink``); ``rig`` gives the protocols that name their sensors the
    rig's size and its ``[arcos]`` / ``[mavlink]`` table."""
    try:
        make = DECODERS[name]
    except KeyError:
        raise InputError(f"unknown protocol {name!r}; known: {', '.join(sorted(DECODERS))}") from None
    return make(rig)


def holds_frames(data: bytes) -> bool:
    """Whether `data` (a file's head) holds a checked packet of any
    protocol: a log, whatever its wire (checked before a recording
    replaces it). Packets count, not only frames: without its rig a MAVLink
    decoder makes no frame of good messages, an ARCOS log may hold only
    its SYNC packets."""
    for make in DECODERS.values():
        try:
            dec = make(None)
            if dec.feed(data):
                return True
        except Exception:   # noqa: BLE001 - a decoder that cannot run without its rig says no
            continue
        st = dec.stats
        if any(getattr(st, name, 0) > 0 for name in ("frames_ok", "messages_ok", "sync_replies", "other_packets")):
            return True
    return False


class Talker:
    """Carries a talking decoder's bytes to the line: the handshake and
    keep-alives from ``poll``, the goodbye from ``close``. ``write`` is the
    port's write; None (a replayed log) sends nothing."""

    def __init__(self, decoder: Decoder, write: Callable[[bytes], object] | None) -> None:
        self.decoder = decoder
        self.write = write
        self.bytes_sent = 0

    def _send(self, data: bytes) -> None:
        if data and self.write is not None:
            self.write(data)
            self.bytes_sent += len(data)

    def poll(self, now_s: float) -> None:
        poll = getattr(self.decoder, "poll", None)
        if poll is not None:
            self._send(poll(now_s))

    def close(self) -> None:
        close = getattr(self.decoder, "close", None)
        if close is not None:
            try:
                self._send(close())
            except OSError:
                pass  # the line is gone: nobody to say goodbye to
