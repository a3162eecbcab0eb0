"""The bridge: bytes from a frame source in, a map out. No I/O of its own
(sources.py reads, mapio.py writes), so tests can drive it directly."""
from __future__ import annotations

import time
from collections import deque
from dataclasses import asdict, dataclass, field
from typing import Any, BinaryIO

import numpy as np

from .errors import SonarmapError
from .mapper import Mapper
from .protocol import Decoder, DecoderStats, Frame


# Update times kept for the p99: the most recent ones, so a robot mapping
# for hours holds a bounded history.
TIMING_WINDOW = 100_000


@dataclass
class BridgeStats:
    updates: int = 0              # frames applied to the map
    rejected_inputs: int = 0      # frames the mapper refused (bad pose/range/count)
    skipped_no_pose: int = 0      # frames without POSE_VALID
    bytes_read: int = 0
    update_ns_total: int = 0
    update_ns: deque[int] = field(default_factory=lambda: deque(maxlen=TIMING_WINDOW), repr=False)

    def summary(self) -> dict[str, Any]:
        t = np.asarray(self.update_ns, dtype=np.float64) / 1e3
        out = {k: v for k, v in asdict(self).items() if k not in ("update_ns", "update_ns_total")}
        out["mean_update_us"] = self.update_ns_total / self.updates / 1e3 if self.updates else None
        out["p99_update_us"] = float(np.percentile(t, 99)) if t.size else None
        return out


class Bridge:
    """Decodes bytes with a protocol decoder and applies each frame to a
    mapper. ``record`` (a binary file) receives every byte read, so that a
    replay of it rebuilds the same map bit for bit."""

    def __init__(self, mapper: Mapper, decoder: Decoder, record: BinaryIO | None = None) -> None:
        self.mapper = mapper
        self.decoder = decoder
        self.record = record
        self.stats = BridgeStats()
        self.last_frame: Frame | None = None
        self.rejections: dict[str, int] = {}   # why -> frames refused for it

    def feed(self, data: bytes, limit: int | None = None) -> int:
        """Takes bytes as they came off the wire; returns frames applied.
        With ``limit`` no frame is applied once the map holds that many
        (the rest of the chunk is decoded and dropped)."""
        if not data:
            return 0
        self.stats.bytes_read += len(data)
        if self.record is not None:
            self.record.write(data)
        applied = 0
        n_rig = len(self.mapper.rig)
        for frame in self.decoder.feed(data):
            if limit is not None and self.stats.updates >= limit:
                break
            self.last_frame = frame
            if not frame.pose_valid:
                self.stats.skipped_no_pose += 1
                continue
            if frame.sensors is None and len(frame.range_mm) != n_rig:
                # Said here, where the rig is known: the library only
                # knows that the count is wrong.
                self._reject(f"the frames carry {len(frame.range_mm)} ranges, the rig "
                             f"{self.mapper.rig.name} has {n_rig} sensors")
                continue
            t0 = time.perf_counter_ns()
            try:
                if frame.sensors is None:
                    self.mapper.update(frame.pose, frame.ranges_m)
                else:  # only the sonars that fired (ARCOS, MAVLink)
                    self.mapper.update_subset(frame.pose, frame.sensors, frame.ranges_m)
            except SonarmapError as exc:
                self._reject(str(exc))
                continue
            dt_ns = time.perf_counter_ns() - t0
            self.stats.update_ns.append(dt_ns)
            self.stats.update_ns_total += dt_ns
            self.stats.updates += 1
            applied += 1
        return applied

    def mapped(self) -> bool:
        """Whether any cell has left the prior: frames applied whose cones all
        fall off the grid (odometry in another frame than the map's), whose
        readings were all gated, or that moved no cell (no-echoes an inverse
        model does not clear on) change nothing, and such a run mapped
        nothing. The test is the map itself, not the counters."""
        if self.stats.updates == 0:
            return False
        prior = np.float32(self.mapper.params["prior_logit"])
        return bool(np.any(self.mapper.logits() != prior))

    def _reject(self, why: str) -> None:
        self.stats.rejected_inputs += 1
        self.rejections[why] = self.rejections.get(why, 0) + 1

    def summary(self) -> dict[str, Any]:
        """Decoder, bridge and mapper counters, as --stats-json writes them."""
        out: dict[str, Any] = dict(asdict(self.decoder.stats))
        out.update(self.stats.summary())
        out["mapper"] = asdict(self.mapper.stats)
        out["protocol"] = self.decoder.name
        out["rejections"] = dict(self.rejections)
        return out

    def coverage(self) -> float:
        """Share of cells no longer at the prior."""
        cells = self.mapper.logits()
        return float(np.count_nonzero(cells != self.mapper.params["prior_logit"])) / cells.size


# Bytes without one valid frame before the line's settings are suspect:
# some forty of the largest native frames.
NO_FRAME_HINT_BYTES = 4096
# Frames that failed their check, from which a stream without a valid frame
# may be a damaged line too, not only another baud rate or protocol (random
# bytes pass a native header check about once in 100 kB, MAVLink's weaker
# one every few kB: the count cannot tell the two apart, so both are said).
CHECK_FAILURES_HINT = 3
LOSS_REPORT_PERIOD_S = 10.0


def no_frame_hint(stats: DecoderStats, settings: str) -> str | None:
    """What to suspect of a stream that gave no valid frame if some of its
    frames failed their check; None if none did (then another baud rate or
    protocol is the likely cause)."""
    if stats.crc_errors < CHECK_FAILURES_HINT:
        return None
    return f"its frames fail their check: a noisy or faulty line, or wrong {settings}?"


class LineWatch:
    """Says what the counters mean while it happens, so that nothing is
    lost silently: a line carrying no valid frame (wrong baud or protocol),
    frames lost in sequence gaps (damaged on the line, or a reader slower
    than the line overrunning its buffers). ``check`` returns the new
    messages, at most one about losses per LOSS_REPORT_PERIOD_S."""

    def __init__(self, bridge: Bridge, settings: str | None) -> None:
        """``settings``: the options to suspect when no frame comes (e.g.
        "--baud or --protocol" on a port); None: a replay, with no such
        hint and no losses said as they happen (its final message says
        both)."""
        self.bridge = bridge
        self.settings = settings
        self.said_no_frame = False
        self.lost_said = 0
        self.t_said = -LOSS_REPORT_PERIOD_S

    def no_frame(self) -> str | None:
        """The hint while no valid frame has come in NO_FRAME_HINT_BYTES."""
        b, d = self.bridge.stats, self.bridge.decoder.stats
        if self.settings is None or d.frames_ok or b.bytes_read < NO_FRAME_HINT_BYTES:
            return None
        hint = no_frame_hint(d, self.settings) or f"wrong {self.settings}?"
        return f"no valid frame in {b.bytes_read} bytes: {hint}"

    def lost(self) -> str | None:
        d = self.bridge.decoder.stats
        if d.seq_lost == 0:
            return None
        return (f"{d.seq_lost} frames lost in {d.seq_gaps} sequence gaps (damaged on the "
                f"line, or the reader is slower than the line: an overrun)")

    def check(self, now_s: float) -> list[str]:
        out = []
        hint = self.no_frame()
        if hint is not None and not self.said_no_frame:
            self.said_no_frame = True
            out.append(hint)
        lost = self.bridge.decoder.stats.seq_lost
        if self.settings is not None and lost > self.lost_said and now_s - self.t_said >= LOSS_REPORT_PERIOD_S:
            self.lost_said, self.t_said = lost, now_s
            out.append(self.lost() or "")
        return out
