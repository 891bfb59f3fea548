# Rule: a server's mission clock outlives the process. The epoch of mission time 0 and the
# time scale are kept in the data directory beside the store, written atomically (and
# fsynced), so a server restarted without --mission-start continues the same mission time:
# its new writes are not hidden behind its pre-crash values and its packets are not stale
# to its peers. A start given on the command line wins and replaces the stored one.
"""The persisted mission timing (start epoch, time scale) of a vehicle's data directory."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

from wm_server.durable_file import read_if_present, write_durably

MISSION_FILE = "mission.json"


class MissionTimingError(ValueError):
    """The timing given or stored is unusable; the message says which and why."""


@dataclass(frozen=True, slots=True)
class MissionTiming:
    """Mission time 0 as a wall-clock epoch second, and mission seconds per wall second."""

    start_epoch_s: float
    time_scale: float

    def __post_init__(self) -> None:
        if not math.isfinite(self.start_epoch_s):
            raise MissionTimingError(f"mission start must be finite, got {self.start_epoch_s}")
        if not math.isfinite(self.time_scale) or self.time_scale <= 0:
            raise MissionTimingError(f"time scale must be a positive number, got "
                                     f"{self.time_scale}")


def read_timing(data_dir: Path) -> MissionTiming | None:
    """The timing stored in ``data_dir`` (None if there is none); MissionTimingError if the
    file is unreadable or malformed."""
    path = data_dir / MISSION_FILE
    text = read_if_present(path, MissionTimingError)
    if text is None:
        return None
    try:
        raw = json.loads(text)
        return MissionTiming(float(raw["mission_start_epoch_s"]), float(raw["time_scale"]))
    except (ValueError, KeyError, TypeError) as exc:
        raise MissionTimingError(f"{path} is malformed ({exc}); delete it or pass "
                                 "--mission-start") from None


def write_timing(data_dir: Path, timing: MissionTiming) -> None:
    """Store ``timing`` in ``data_dir``: a temp file, fsync, rename, fsync of the directory."""
    write_durably(data_dir / MISSION_FILE,
                  json.dumps({"mission_start_epoch_s": timing.start_epoch_s,
                              "time_scale": timing.time_scale}) + "\n")


def resolve_timing(
    data_dir: Path, *, start_epoch_s: float | None, time_scale: float | None,
    now_epoch_s: float,
) -> tuple[MissionTiming, str]:
    """The timing to run with, and one line saying where it came from.

    A given start or scale wins (and is stored); what is not given comes from the data
    directory; a fresh directory starts mission time at ``now_epoch_s`` with scale 1.
    """
    stored = read_timing(data_dir)
    start = start_epoch_s if start_epoch_s is not None else (
        stored.start_epoch_s if stored is not None else now_epoch_s)
    scale = time_scale if time_scale is not None else (
        stored.time_scale if stored is not None else 1.0)
    timing = MissionTiming(float(start), float(scale))
    if stored is None:
        how = "new mission clock" if start_epoch_s is None else "mission start from the options"
    elif timing == stored:
        how = "mission clock continued from the data directory"
    else:
        how = (f"mission clock replaced: start {stored.start_epoch_s} -> {timing.start_epoch_s}"
               f", scale {stored.time_scale} -> {timing.time_scale}")
    if timing != stored:
        write_timing(data_dir, timing)
    return timing, how
