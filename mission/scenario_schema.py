# Rule: the scenario file's schema, written once: each TOML key's type, unit and allowed
# range is declared here (msgspec), the [link] table is the link's own ChannelParams, and
# FIELDS maps every key to the Scenario field that holds it. Nothing else checks values.
"""The TOML shape of a scenario (tables, keys, types, ranges) and its mapping to Scenario.

Every key of a table is required; an overlay file gets the keys it leaves out from the
default scenario before it is checked (``mission.scenario.parse_scenario``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict
from typing import Annotated, Any, Literal

import msgspec
from msgspec import Meta

from wm_client.model import check_vehicle_id
from wm_server.config_files import check_keys, decode
from wm_server.link.settings import ChannelParams

Positive = Annotated[float, Meta(gt=0.0)]
NonNegative = Annotated[float, Meta(ge=0.0)]
AtLeastOne = Annotated[int, Meta(ge=1)]
Start = Literal["centre", "corner"] | tuple[float, float]
"""A start position: the area's centre, its south-west corner, or ``[east, north]`` m."""
Method = Literal["efficient", "greedy", "improved", "auction"]
Probability = Annotated[float, Meta(gt=0.0, le=1.0)]
Detection = Literal["geometric", "schedule"]
DETECTION_MODES: tuple[str, ...] = ("geometric", "schedule")
"""``[targets] detection``: the swath sensor on the search track, or the paper's schedule."""
LinkMode = Literal["reliable", "paper-like"]
LINK_MODES: tuple[str, ...] = ("reliable", "paper-like")
"""``[sync] mode``: our sync core with acknowledgements and repair, or each value sent once."""


class ScenarioError(ValueError):
    """A scenario file or override that is missing a value or holds a bad one."""


class AreaTable(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """``[area]``: the square search area."""

    side_m: Positive
    depth_m: NonNegative


class TargetsTable(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """``[targets]``: how many, where, and when the search vehicle finds them."""

    count: AtLeastOne
    margin_m: NonNegative
    detection: Detection
    detection_period_s: Positive


class SearchTable(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """``[search]``: the search vehicle (the leader)."""

    vehicle: str
    speed_mps: Positive
    start: Start
    swath_m: Positive
    lane_spacing_m: Positive
    detection_probability: Probability


class InspectionTable(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """``[inspection]``: the inspection vehicles ``iauv1..iauvN``."""

    vehicles: AtLeastOne
    speed_mps: Positive
    start: Start
    start_spacing_m: NonNegative
    duration_s: NonNegative
    arrival_tolerance_m: Positive


class PlanningTable(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """``[planning]``: allocation method and the planners' periods."""

    method: Method
    replan_period_s: Positive
    executor_check_period_s: Positive
    position_report_period_s: Positive


class MissionTable(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """``[mission]``: when a mission gives up."""

    time_limit_s: Positive


class LivenessTable(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """``[liveness]``: how often a silent vehicle still sends (peers' failure detection),
    and how long a vehicle given up on keeps the work it started."""

    heartbeat_s: NonNegative
    takeover_after_s: NonNegative


class SyncTable(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """``[sync]``: how the world-model servers replicate over the link."""

    mode: LinkMode


class CalibrationTable(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """``[calibration]``: the seed range the scenario's open values were fitted on."""

    seeds: tuple[int, int]


TABLES: dict[str, Any] = {
    "area": AreaTable, "targets": TargetsTable, "search": SearchTable,
    "inspection": InspectionTable, "planning": PlanningTable, "mission": MissionTable,
    "link": ChannelParams, "liveness": LivenessTable, "sync": SyncTable,
    "calibration": CalibrationTable,
}
"""Every table of a scenario file and its schema (``[link]`` is wm_server's ChannelParams)."""

FIELDS: dict[str, tuple[str, str]] = {
    "area_side_m": ("area", "side_m"), "depth_m": ("area", "depth_m"),
    "targets": ("targets", "count"), "target_margin_m": ("targets", "margin_m"),
    "detection": ("targets", "detection"),
    "detection_period_s": ("targets", "detection_period_s"),
    "search_vehicle": ("search", "vehicle"), "search_speed_mps": ("search", "speed_mps"),
    "search_start_m": ("search", "start"),
    "search_lane_spacing_m": ("search", "lane_spacing_m"),
    "search_swath_m": ("search", "swath_m"),
    "detection_probability": ("search", "detection_probability"),
    "inspection_vehicles": ("inspection", "vehicles"),
    "inspection_speed_mps": ("inspection", "speed_mps"),
    "inspection_start_m": ("inspection", "start"),
    "inspection_start_spacing_m": ("inspection", "start_spacing_m"),
    "inspection_duration_s": ("inspection", "duration_s"),
    "arrival_tolerance_m": ("inspection", "arrival_tolerance_m"),
    "method": ("planning", "method"), "replan_period_s": ("planning", "replan_period_s"),
    "executor_check_period_s": ("planning", "executor_check_period_s"),
    "position_report_period_s": ("planning", "position_report_period_s"),
    "time_limit_s": ("mission", "time_limit_s"),
    "heartbeat_s": ("liveness", "heartbeat_s"),
    "takeover_after_s": ("liveness", "takeover_after_s"),
    "link_mode": ("sync", "mode"),
    "calibration_seeds": ("calibration", "seeds"),
}
"""Scenario field -> (table, key) of the file; ``link`` is the whole ``[link]`` table."""


def _start_m(start: Start, side_m: float, depth_m: float) -> tuple[float, float, float]:
    if start == "centre":
        return (side_m / 2.0, side_m / 2.0, depth_m)
    if start == "corner":
        return (0.0, 0.0, depth_m)
    east, north = start
    return (float(east), float(north), depth_m)


def scenario_fields(data: Mapping[str, Any]) -> dict[str, Any]:
    """Check complete scenario tables; the Scenario's fields (``name`` excluded).

    ScenarioError names the first problem: an unknown table or key (with the closest
    known one), a missing key, a wrong type or a value out of its range.
    """
    check_keys(data, ("name", *TABLES), "", ScenarioError)
    for table in TABLES:
        if table not in data:
            raise ScenarioError(f"scenario is missing the [{table}] table")
        if not isinstance(data[table], Mapping):
            raise ScenarioError(f"[{table}] must be a table, got {data[table]!r}")
    tables = {name: decode(data[name], schema, name, ScenarioError)
              for name, schema in TABLES.items()}
    area: AreaTable = tables["area"]
    fields: dict[str, Any] = {"link": tables["link"]}
    for field, (table, key) in FIELDS.items():
        fields[field] = getattr(tables[table], key)
    fields["search_start_m"] = _start_m(tables["search"].start, area.side_m, area.depth_m)
    fields["inspection_start_m"] = _start_m(tables["inspection"].start, area.side_m,
                                            area.depth_m)
    _check_together(fields)
    return fields


def scenario_tables(fields: Mapping[str, Any]) -> dict[str, Any]:
    """The inverse of ``scenario_fields``: a Scenario's fields as the file's tables."""
    tables: dict[str, dict[str, Any]] = {name: {} for name in TABLES if name != "link"}
    for field, (table, key) in FIELDS.items():
        value = fields[field]
        if key == "start":
            value = list(value[:2])
        elif key == "seeds":
            value = list(value)
        tables[table][key] = value
    link = fields["link"]
    if not isinstance(link, ChannelParams):
        raise ScenarioError(f"link must be a ChannelParams, got {type(link).__name__}")
    out: dict[str, Any] = dict(tables)
    out["link"] = {k: v for k, v in asdict(link).items() if v is not None}
    return out


def _check_together(fields: Mapping[str, Any]) -> None:
    """The checks that involve more than one key."""
    if 2 * fields["target_margin_m"] >= fields["area_side_m"]:
        raise ScenarioError("[targets] margin_m must be less than half of [area] side_m")
    try:
        check_vehicle_id(fields["search_vehicle"])
    except ValueError as exc:
        raise ScenarioError(f"[search] vehicle: {exc}") from None
    if fields["search_vehicle"].startswith("iauv"):
        raise ScenarioError("[search] vehicle must not start with 'iauv' (the inspection "
                            "vehicles' names)")
    if fields["detection"] == "geometric" and (
            fields["search_lane_spacing_m"] > fields["search_swath_m"]):
        raise ScenarioError(
            f"[search] lane_spacing_m ({fields['search_lane_spacing_m']:g}) exceeds swath_m "
            f"({fields['search_swath_m']:g}): targets between the lanes would never be detected")
    low, high = fields["calibration_seeds"]
    if low > high:
        raise ScenarioError(f"[calibration] seeds [{low}, {high}] is not a range (first > last)")
