# Rule: one argparse type per kind of value, shared by every command (the server's options
# here in wm_server, the rest in auvwm), so the same idea has the same range and the same
# error message everywhere. A bad value is an argparse error: one usage line, exit 2.
"""argparse types (counts, target counts, seeds, durations, endpoints, vehicle ids) and
output-path checks."""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path

from wm_client.model import check_vehicle_id
from wm_client.transport import check_endpoint


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def _whole(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None


def _at_least(value: float, text: str, low: float, *, strict: bool) -> None:
    """ArgumentTypeError unless ``value`` > ``low`` (``strict``) or >= ``low``."""
    if value > low or (value == low and not strict):
        return
    words = f"> {low:g}" if strict else ("at least 1" if low == 1 else f">= {low:g}")
    raise argparse.ArgumentTypeError(f"must be {words}, got {text}")


def positive_int(text: str) -> int:
    """An integer >= 1 (counts: vehicles, sets, workers; targets: ``target_count``)."""
    value = _whole(text)
    _at_least(value, text, 1, strict=False)
    return value


# The most targets one mission may have. A mission's cost grows faster than its target
# count (every target is clustered, allocated, ordered and replicated to every vehicle):
# `auvwm mission --targets N` on the paper scenario took 5.3 s at N = 100 and 17 s at 200
# (load average 0.5), 36 s at 250 and 55 s at 300 (load 2.3), and 76 s, hitting its time
# limit, at 400; on the wide scenario 31 s at 200 (load 0.7). 200 keeps a mission well under
# a minute on an idle machine; the scenarios, docs and tests use 30 at most. (Benchmarks
# that load a team with more targets write them without this option.)
MAX_TARGETS = 200


def target_count(text: str) -> int:
    """A mission's number of targets: 1 to ``MAX_TARGETS``."""
    value = positive_int(text)
    if value > MAX_TARGETS:
        raise argparse.ArgumentTypeError(
            f"must be at most {MAX_TARGETS} (a bigger mission takes minutes to simulate), "
            f"got {text}")
    return value


def non_negative_int(text: str) -> int:
    """An integer >= 0."""
    value = _whole(text)
    _at_least(value, text, 0, strict=False)
    return value


def seed_int(text: str) -> int:
    """A seed: an integer >= 0."""
    return non_negative_int(text)


def finite_float(text: str) -> float:
    """Any finite number (an epoch second, a mission time)."""
    return _number(text)


def positive_float(text: str) -> float:
    """A finite number > 0 (time scales, periods, timeouts)."""
    value = _number(text)
    _at_least(value, text, 0, strict=True)
    return value


def non_negative_float(text: str) -> float:
    """A finite number >= 0 (delays, lead times)."""
    value = _number(text)
    _at_least(value, text, 0, strict=False)
    return value


def endpoint(text: str) -> str:
    """A Zenoh endpoint ``tcp/<host>:<port>``."""
    try:
        return check_endpoint(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def vehicle_id(text: str) -> str:
    """A vehicle id like ``iauv1``."""
    try:
        return check_vehicle_id(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def check_output_file(text: str | Path, suffix: str | None = None) -> Path:
    """A file a command will write: its folder must exist and be writable, and it must end
    in ``suffix`` if given. Call it before the work, not after; ValueError says why."""
    path = Path(text)
    if suffix is not None and path.suffix.lower() != suffix:
        raise ValueError(f"must name a {suffix} file, got {str(text)!r}")
    folder = path.parent
    if not folder.is_dir():
        raise ValueError(f"the folder {str(folder)!r} of {str(text)!r} does not exist")
    if not os.access(folder, os.W_OK):
        raise ValueError(f"the folder {str(folder)!r} is not writable")
    if path.is_dir():
        raise ValueError(f"{str(text)!r} is a directory")
    return path


def prepare_output_dir(text: str | Path) -> Path:
    """A folder a command will write into, created now (with its parents) so that a bad
    path fails before the work; ValueError says why."""
    path = Path(text)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(f"cannot create the folder {str(text)!r}: "
                         f"{exc.strerror or exc}") from None
    if not os.access(path, os.W_OK):
        raise ValueError(f"the folder {str(text)!r} is not writable")
    return path


def check_empty_dir(text: str | Path, hint: str) -> Path:
    """A folder a command will fill from scratch: missing (it is created later) or empty, so
    nothing in it is overwritten or mixed with the new files. Writes nothing; ValueError
    says why, ending in ``hint`` (what to do instead)."""
    path = Path(text)
    if not path.exists() and not path.is_symlink():
        return path
    if not path.is_dir():
        raise ValueError(f"{str(text)!r} is not a directory ({hint})")
    try:
        empty = next(path.iterdir(), None) is None
    except OSError as exc:
        raise ValueError(f"cannot read the folder {str(text)!r}: "
                         f"{exc.strerror or exc}") from None
    if not empty:
        raise ValueError(f"{str(text)!r} is not empty ({hint})")
    return path


def background_cpus(text: str) -> frozenset[int] | None:
    """``auto``, ``all`` or a CPU list (``1,3-5``) as the server's background CPU set
    (None: no pinning); see ``wm_server/store/background_cpus.py``."""
    # imported here: the store package loads pyoxigraph, which no other command needs
    from wm_server.store.background_cpus import allowed_cpus, choose_background_cpus

    try:
        return choose_background_cpus(text.strip(), allowed_cpus())
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
