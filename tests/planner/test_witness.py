# Rule: a peer is given up on only if a majority of the team was heard through its
# silence. Hand-made liveness views on a hand-driven mission time: no simulator.
"""Witnessed silences (planner.witness) and the executor's use of them."""

from __future__ import annotations

from planner.witness import SilenceWitness
from wm_client.api import PeerLiveness


def _view(peer: str, last_heard_s: float | None, now_s: float, threshold_s: float
          ) -> PeerLiveness:
    silence = now_s - (last_heard_s if last_heard_s is not None else 0.0)
    return PeerLiveness(peer, last_heard_s, silence, 10, 2, 0.2, threshold_s,
                        silence > threshold_s)


def _drive(witness: SilenceWitness, heard: dict[str, list[float]], thresholds: dict[str, float],
           until_s: float, step_s: float = 1.0) -> list[PeerLiveness]:
    """Observe every ``step_s`` up to ``until_s``; ``heard``: each peer's packet times."""
    views: list[PeerLiveness] = []
    t = 0.0
    while t <= until_s:
        views = []
        for peer in sorted(heard):
            past = [s for s in heard[peer] if s <= t]
            views.append(_view(peer, past[-1] if past else None, t, thresholds[peer]))
        witness.observe(t, views)
        t += step_s
    return views


def _every_10s(*spans: tuple[int, int]) -> list[float]:
    """Packet times every 10 s over each (from, to) span, both ends included."""
    return [float(t) for start, end in spans for t in range(start, end + 1, 10)]


def test_a_vehicle_cut_off_from_all_gives_nobody_up_though_one_threshold_is_shorter():
    # the attack of seed 44003: this vehicle hears nobody from 100 s; iauv1's threshold
    # here is 300 s, sauv1's 900 s, so at 500 s iauv1 is suspected and sauv1 is not
    heard = {"iauv1": _every_10s((0, 100)),
             "sauv1": _every_10s((0, 100))}
    thresholds = {"iauv1": 300.0, "sauv1": 900.0}
    witness = SilenceWitness()
    views = _drive(witness, heard, thresholds, 500.0)
    assert [v.peer for v in views if v.suspected] == ["iauv1"]
    assert witness.witnessed(500.0, views, {"iauv1"}) == frozenset()


def test_a_dead_peer_is_given_up_when_the_rest_of_the_team_was_heard_throughout():
    heard = {"iauv1": _every_10s((0, 100)),
             "sauv1": _every_10s((0, 600))}
    thresholds = {"iauv1": 300.0, "sauv1": 300.0}
    witness = SilenceWitness()
    views = _drive(witness, heard, thresholds, 500.0)
    assert witness.witnessed(500.0, views, {"iauv1"}) == {"iauv1"}
    # heard at 500 s; its 10 s silences are shorter than any threshold: not kept
    assert witness.longest_silence_s("sauv1", 200.0, 500.0) == 0.0


def test_just_after_a_heal_the_cut_still_shows_in_the_witness():
    # both fell silent at 100 s; the link came back at 450 s and only sauv1 was heard:
    # its 350 s silence reaches into the last threshold (300 s), so it witnesses nothing
    # until it has been heard for a whole threshold after the heal
    heard = {"iauv1": _every_10s((0, 100)),
             "sauv1": _every_10s((0, 100), (450, 999))}
    thresholds = {"iauv1": 300.0, "sauv1": 300.0}
    witness = SilenceWitness()
    views = _drive(witness, heard, thresholds, 480.0)
    assert not views[1].suspected  # sauv1 is heard again
    assert witness.longest_silence_s("sauv1", 180.0, 480.0) == 350.0
    assert witness.witnessed(480.0, views, {"iauv1"}) == frozenset()
    views = _drive(witness, heard, thresholds, 760.0)
    assert witness.witnessed(760.0, views, {"iauv1"}) == {"iauv1"}


def test_a_look_away_counts_as_a_silence_until_a_threshold_was_watched_again():
    # the planner did not look between 100 s and 400 s (an inspection): sauv1 seems
    # silent for those 300 s, then witnesses again once watched for a threshold (200 s)
    witness = SilenceWitness()
    views = [_view("iauv1", 50.0, 100.0, 200.0), _view("sauv1", 99.0, 100.0, 200.0)]
    witness.observe(100.0, views)
    views = [_view("iauv1", 50.0, 400.0, 200.0), _view("sauv1", 399.0, 400.0, 200.0)]
    witness.observe(400.0, views)
    assert witness.longest_silence_s("sauv1", 200.0, 400.0) == 300.0
    assert witness.witnessed(400.0, views, {"iauv1"}) == frozenset()
    for t in range(401, 601):
        views = [_view("iauv1", 50.0, float(t), 200.0), _view("sauv1", float(t), float(t),
                                                             200.0)]
        witness.observe(float(t), views)
    assert witness.witnessed(600.0, views, {"iauv1"}) == {"iauv1"}


def test_a_planner_starting_late_knows_the_silences_of_now_only():
    witness = SilenceWitness()
    assert witness.longest_silence_s("sauv1", 0.0, 20.0) is None
    views = [_view("iauv1", 10.0, 20.0, 5.0), _view("sauv1", 19.0, 20.0, 5.0)]
    witness.observe(20.0, views)
    assert witness.longest_silence_s("sauv1", 0.0, 20.0) == 1.0
    assert witness.witnessed(20.0, views, {"iauv1", "iauv9"}) == {"iauv1"}
    # sauv1 sent at 21 and 29, seen only at 30: one silence of 10 s (over-estimated)
    later = [_view("iauv1", 10.0, 30.0, 5.0), _view("sauv1", 29.0, 30.0, 5.0)]
    witness.observe(30.0, later)
    assert witness.longest_silence_s("sauv1", 25.0, 30.0) == 10.0
    assert witness.witnessed(30.0, later, {"iauv1"}) == frozenset()


def test_a_team_of_two_never_witnesses():
    witness = SilenceWitness()
    views = [_view("sauv1", 0.0, 1000.0, 100.0)]
    witness.observe(1000.0, views)
    assert witness.witnessed(1000.0, views, {"sauv1"}) == frozenset()


def test_a_peer_last_heard_before_the_other_fell_silent_too_is_no_witness():
    # iauv1 last heard at 100 s (threshold 90 s: suspected from 190 s); sauv1 at 150 s
    # and then nothing: at 200 s its 50 s silence is short, but it was not heard since
    # iauv1 became suspected, so both may have gone quiet in one cut
    witness = SilenceWitness()
    for t in range(100, 201):
        views = [_view("iauv1", 100.0, float(t), 90.0),
                 _view("sauv1", min(float(t), 150.0), float(t), 1000.0)]
        witness.observe(float(t), views)
    assert witness.witnessed(200.0, views, {"iauv1"}) == frozenset()
    views = [_view("iauv1", 100.0, 201.0, 90.0), _view("sauv1", 201.0, 201.0, 1000.0)]
    witness.observe(201.0, views)  # sauv1 heard again: its 51 s silence is short enough
    assert witness.witnessed(201.0, views, {"iauv1"}) == {"iauv1"}
