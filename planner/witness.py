# Rule: a silence is only evidence against a peer if the rest of the team was heard
# meanwhile. A vehicle cut off from everyone sees every peer fall silent at once, and its
# per-peer suspicion thresholds differ (each is learnt from that peer's own losses), so it
# may give one peer up while still trusting another it has not heard either: both sides
# of a partition would then take the same task. A peer is given up on only while a
# majority of the team (this vehicle counted) has witnesses: peers not suspected, heard
# since the peer became suspected (two peers that fell silent together witness nothing),
# with no silence as long as the peer's suspicion threshold in the last such threshold (a
# silence that reaches into that window counts whole, so just after a heal the cut still
# shows).
# Pure bookkeeping on the liveness views handed in: no clock, no I/O.
"""Witnessed silences: give a peer up only if the rest of the team was heard meanwhile."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

from wm_client.api import PeerLiveness

KEEP_THRESHOLDS = 2.0
"""Silences are remembered for this many of the longest suspicion threshold in view."""


@dataclass(slots=True)
class _Witness:
    """What one peer's packets looked like, from the views observed so far."""

    last_s: float  # its last packet seen
    silences: list[tuple[float, float]] = field(default_factory=list)
    """Past silences (from, to) at least as long as the shortest threshold in view."""


class SilenceWitness:
    """Tracks each peer's silences from successive liveness views (``observe``), which
    give only each peer's last packet time: two packets between two observations count as
    one, so a silence can only be over-estimated (a planner that did not look for a while,
    e.g. during an inspection, sees one long silence until it has watched for a
    threshold again). A planner starting late knows only each peer's silence at its first
    observation, nothing of the silences before."""

    def __init__(self) -> None:
        self._peers: dict[str, _Witness] = {}

    def observe(self, now_s: float, views: Sequence[PeerLiveness]) -> None:
        """Take in the liveness views read at ``now_s`` (mission time)."""
        if not views:
            return
        shortest = min(v.suspect_after_s for v in views)
        forget_before = now_s - KEEP_THRESHOLDS * max(v.suspect_after_s for v in views)
        for view in views:
            state = self._peers.get(view.peer)
            heard = view.last_heard_s
            if state is None:  # its silence now is known, not what came before
                self._peers[view.peer] = _Witness(now_s - view.silence_s)
                continue
            if heard is not None and heard > state.last_s:
                if heard - state.last_s >= shortest:
                    state.silences.append((state.last_s, heard))
                state.last_s = heard
            state.silences = [s for s in state.silences if s[1] >= forget_before]

    def longest_silence_s(self, peer: str, since_s: float, now_s: float) -> float | None:
        """The longest silence of ``peer`` that reaches past ``since_s`` (counted whole),
        its current one included; None if it was never observed."""
        state = self._peers.get(peer)
        if state is None:
            return None
        longest = now_s - state.last_s
        for start_s, end_s in state.silences:
            if end_s > since_s:
                longest = max(longest, end_s - start_s)
        return longest

    def witnessed(self, now_s: float, views: Sequence[PeerLiveness],
                  candidates: Iterable[str]) -> frozenset[str]:
        """The ``candidates`` (peers about to be given up on) whose silence a majority of
        the team witnessed: this vehicle and every other peer, not suspected, heard since
        the candidate became suspected, with no silence as long as the candidate's
        threshold within the last threshold (``views``: the team less this vehicle)."""
        by_peer = {v.peer: v for v in views}
        team = len(by_peer) + 1
        out = set()
        for peer in candidates:
            view = by_peer.get(peer)
            if view is None:
                continue
            threshold_s = view.suspect_after_s
            suspected_since_s = now_s - view.silence_s + threshold_s
            witnesses = 1
            for other in by_peer.values():
                if other.peer == peer or other.suspected or other.last_heard_s is None \
                        or other.last_heard_s <= suspected_since_s:
                    continue  # (two peers silent since about the same time: no witness)
                gap_s = self.longest_silence_s(other.peer, now_s - threshold_s, now_s)
                if gap_s is not None and gap_s < threshold_s:
                    witnesses += 1
            if 2 * witnesses > team:
                out.add(peer)
        return frozenset(out)
