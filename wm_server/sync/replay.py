# Rule: one peer's packet numbers as heard here. The same window both rejects replays
# (a packet seq already heard, or older than the window) and produces the compact
# acknowledgement (highest seq + bitmap of the ones missing below it) we piggyback.
"""Sliding replay window and acknowledgement state for one peer."""

from __future__ import annotations

from wm_server.sync.codec import ACK_WINDOW

REPLAY_WINDOW = 64


class ReceiveWindow:
    """Packet seqs heard from one peer: the highest, and a bitmap of the 64 before it."""

    __slots__ = ("_heard_mask", "highest_seq")

    def __init__(self) -> None:
        self.highest_seq: int | None = None
        self._heard_mask = 0  # bit i set: packet highest_seq - 1 - i was heard

    def is_fresh(self, seq: int) -> bool:
        """True if ``seq`` has not been heard and is not older than the window."""
        if self.highest_seq is None or seq > self.highest_seq:
            return True
        back = self.highest_seq - 1 - seq
        if back < 0 or back >= REPLAY_WINDOW:
            return False
        return not (self._heard_mask >> back) & 1

    def record(self, seq: int) -> None:
        """Mark ``seq`` heard (call only after ``is_fresh(seq)``)."""
        if self.highest_seq is None:
            self.highest_seq = seq
            return
        if seq > self.highest_seq:
            shift = seq - self.highest_seq
            mask = ((self._heard_mask << 1) | 1) << (shift - 1) if shift <= REPLAY_WINDOW else 0
            self._heard_mask = mask & ((1 << REPLAY_WINDOW) - 1)
            self.highest_seq = seq
        else:
            self._heard_mask |= 1 << (self.highest_seq - 1 - seq)

    def missing_mask(self) -> int:
        """Bit i set: packet ``highest_seq - 1 - i`` was not heard (i < ACK_WINDOW)."""
        return ~self._heard_mask & ((1 << ACK_WINDOW) - 1)
