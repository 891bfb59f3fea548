# Rule: the closing line of `team up` says what a person needs from the monitor's result,
# and leaves out what the result does not hold.
"""team up's readable closing line."""

from __future__ import annotations

from auvwm.live.result_line import result_line


def test_a_completed_mission_gives_its_time_counts_and_duplicates():
    line = result_line({"completed": True, "completion_time_s": 2086.6, "targets": 10,
                        "classified_counts": {"iauv2": 10, "sauv1": 10, "iauv1": 10},
                        "duplicate_inspections": 0, "total_distance_m": 412.4}, 0)
    assert line == ("team up: mission completed at 2087 s mission time (34.8 min); "
                    "10 targets; classified at iauv1 10, iauv2 10, sauv1 10; "
                    "0 duplicate inspections; inspection vehicles travelled 412 m; "
                    "exit code 0")


def test_an_unfinished_mission_says_so_and_when_it_ended():
    line = result_line({"completed": False, "completion_time_s": None, "ended_at_s": 7200.0,
                        "classified_counts": {"sauv1": 7}, "duplicate_inspections": 1}, 1)
    assert line.startswith("team up: mission NOT completed (ended at 7200 s mission time)")
    assert "classified at sauv1 7" in line and "1 duplicate inspection;" in line
    assert line.endswith("exit code 1")


def test_fields_the_result_lacks_are_left_out():
    assert result_line({}, 3) == "team up: mission NOT completed; exit code 3"


def test_a_lost_search_vehicle_shows_the_targets_counted_and_the_new_leader():
    line = result_line({"completed": True, "completion_time_s": 1259.0, "targets": 20,
                        "targets_counted": 7, "leader_changes": [
                            {"t": 1210.974, "term": 1, "vehicle": "iauv1"}]}, 0)
    assert line == ("team up: mission completed at 1259 s mission time (21.0 min); "
                    "20 targets (7 counted for completion); leader iauv1 from 1211 s "
                    "(term 1); exit code 0")
    assert "counted" not in result_line({"targets": 10, "targets_counted": 10}, 0)
