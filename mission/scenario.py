# Rule: every number a mission needs comes from one TOML scenario file (an overlay on the
# default one), checked by mission.scenario_schema into frozen values; the targets' ground
# truth is drawn from a seed only.
"""Scenarios: area, vehicles, link and timing of a mission, and its seeded ground truth."""

from __future__ import annotations

import random
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, replace
from dataclasses import fields as dataclass_fields
from functools import cache
from importlib import resources
from pathlib import Path
from types import MappingProxyType
from typing import Any

from mission.scenario_schema import (
    DETECTION_MODES,
    LINK_MODES,
    ScenarioError,
    scenario_fields,
    scenario_tables,
)
from wm_client.vocabulary import CLASSIFICATIONS
from wm_server.config_files import deep_merge
from wm_server.link.settings import ChannelParams

DEFAULT_SCENARIO = "paper"
"""The packaged scenario a mission runs when none is named."""
SEARCH_ROLE = "search"
INSPECTION_ROLE = "inspection"
__all__ = ["DEFAULT_SCENARIO", "DETECTION_MODES", "INSPECTION_ROLE", "LINK_MODES", "SEARCH_ROLE",
           "Scenario", "ScenarioError",
           "TargetTruth", "VehicleSpec", "generate_targets", "load_scenario", "parse_scenario"]


@dataclass(frozen=True, slots=True)
class VehicleSpec:
    """One vehicle of the team: its id, role, start position and cruise speed."""

    vehicle: str
    role: str
    start_m: tuple[float, float, float]
    speed_mps: float

    @property
    def entity(self) -> str:
        """The vehicle's entity id (``vehicle/<id>``)."""
        return f"vehicle/{self.vehicle}"


@dataclass(frozen=True, slots=True)
class TargetTruth:
    """A target's ground truth: where it is and its true class (when it is found is the
    search sensor's business, ``mission.search_sensor``)."""

    entity: str
    position_m: tuple[float, float, float]
    true_class: str


@dataclass(frozen=True, slots=True)
class Scenario:
    """All values of one mission set-up (see docs/scenario.md for the choices)."""

    name: str
    area_side_m: float
    depth_m: float
    target_margin_m: float
    targets: int
    detection: str
    detection_period_s: float
    search_vehicle: str
    search_speed_mps: float
    search_start_m: tuple[float, float, float]
    search_lane_spacing_m: float
    search_swath_m: float
    detection_probability: float
    inspection_vehicles: int
    inspection_speed_mps: float
    inspection_start_m: tuple[float, float, float]
    inspection_start_spacing_m: float
    inspection_duration_s: float
    arrival_tolerance_m: float
    executor_check_period_s: float
    position_report_period_s: float
    replan_period_s: float
    method: str
    time_limit_s: float
    link: ChannelParams
    heartbeat_s: float = 0.0
    """Longest silence between a vehicle's packets; 0 sends in every own TDMA slot."""
    takeover_after_s: float = 0.0
    """The silence after which work a vehicle given up on had started may be repeated by
    another vehicle (see ``planner.leadership.released_peers``)."""
    link_mode: str = "reliable"
    """``reliable`` (our sync core) or ``paper-like`` (each value sent once, no repair)."""
    calibration_seeds: tuple[int, int] | None = None
    """The seeds the open values were fitted on (first, last); experiments refuse them."""

    def vehicles(self) -> tuple[VehicleSpec, ...]:
        """The team: the search vehicle (the leader) first, then the inspection vehicles.

        Inspection vehicles start on an east-west line through ``inspection_start_m``,
        ``inspection_start_spacing_m`` apart and centred on it.
        """
        team = [VehicleSpec(self.search_vehicle, SEARCH_ROLE, self.search_start_m,
                            self.search_speed_mps)]
        n = self.inspection_vehicles
        east, north, depth = self.inspection_start_m
        for i in range(n):
            offset_m = (i - (n - 1) / 2.0) * self.inspection_start_spacing_m
            team.append(VehicleSpec(f"iauv{i + 1}", INSPECTION_ROLE,
                                    (east + offset_m, north, depth), self.inspection_speed_mps))
        return tuple(team)

    def vehicle(self, vehicle: str) -> VehicleSpec:
        """The spec of one team member by id (what a live vehicle daemon runs)."""
        for spec in self.vehicles():
            if spec.vehicle == vehicle:
                return spec
        known = ", ".join(v.vehicle for v in self.vehicles())
        raise ScenarioError(f"vehicle {vehicle!r} is not in the scenario's team ({known})")

    @property
    def inspection_service_m(self) -> float:
        """One inspection's duration as distance (duration × inspection speed): the
        allocator's ``service_m``, so a makespan term can weigh inspection work."""
        return self.inspection_duration_s * self.inspection_speed_mps

    @property
    def leader(self) -> str:
        """The leader's vehicle id (the search vehicle, as in the paper)."""
        return self.search_vehicle

    def with_overrides(self, **changes: Any) -> Scenario:
        """A copy with some fields replaced, checked like a loaded file."""
        try:
            changed = replace(self, **changes)
        except TypeError as exc:
            raise ScenarioError(str(exc)) from None
        changed.validate()
        return changed

    def validate(self) -> None:
        """Raise ScenarioError naming the first bad value, as loading the file would."""
        fields = {f.name: getattr(self, f.name) for f in dataclass_fields(self)}
        scenario_fields(scenario_tables(fields))


def generate_targets(scenario: Scenario, seed: int) -> tuple[TargetTruth, ...]:
    """The mission's targets (``target/1`` ...), drawn uniformly in the area from ``seed``.

    Each class is uniform over ``CLASSIFICATIONS``. The same scenario and seed always
    give the same targets, so every process of a live team can rebuild the same ground
    truth.
    """
    rng = random.Random(f"targets:{seed}")
    low = scenario.target_margin_m
    high = scenario.area_side_m - scenario.target_margin_m
    out = []
    for k in range(1, scenario.targets + 1):
        position_m = (rng.uniform(low, high), rng.uniform(low, high), scenario.depth_m)
        out.append(TargetTruth(
            entity=f"target/{k}",
            position_m=position_m,
            true_class=rng.choice(CLASSIFICATIONS),
        ))
    return tuple(out)


def parse_scenario(data: Mapping[str, Any], name: str = "scenario",
                   base: Mapping[str, Any] | None = None) -> Scenario:
    """Build and check a Scenario from parsed TOML tables.

    ``data`` may be partial: it is deep-merged onto ``base`` (default: the packaged
    default scenario's tables), so an overlay file holds only what it changes.
    """
    tables = deep_merge(default_tables() if base is None else base, data)
    fields = scenario_fields(tables)
    name = data.get("name", name)
    if not isinstance(name, str) or not name:
        raise ScenarioError(f"name: expected a non-empty string, got {name!r}")
    return Scenario(name=name, **fields)


def _toml(name: str, text: str) -> dict[str, Any]:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"scenario {name!r} is not valid TOML: {exc}") from None


@cache
def _default_tables() -> Mapping[str, Any]:
    return MappingProxyType(_toml(*_packaged_text(DEFAULT_SCENARIO)))


def default_tables() -> dict[str, Any]:
    """A fresh copy of the default scenario's tables (the base of every overlay)."""
    return deep_merge({}, _default_tables())


def packaged_scenarios() -> list[str]:
    """Names of the scenarios shipped as package data (``mission/scenarios/<name>.toml``)."""
    folder = resources.files("mission") / "scenarios"
    return sorted(p.name.removesuffix(".toml") for p in folder.iterdir()
                  if p.name.endswith(".toml"))


def _packaged_text(name: str) -> tuple[str, str]:
    resource = resources.files("mission") / "scenarios" / f"{name}.toml"
    return name, resource.read_text(encoding="utf-8")


def is_scenario_name(name_or_path: str | Path) -> bool:
    """True if ``name_or_path`` names a packaged scenario rather than a file (no ``/``, no
    ``.toml``)."""
    text = str(name_or_path)
    return isinstance(name_or_path, str) and "/" not in text and not text.endswith(".toml")


def scenario_text(name_or_path: str | Path | None = None) -> tuple[str, str]:
    """``(name, TOML text)`` of a packaged scenario name or a scenario file path."""
    if name_or_path is None:
        name_or_path = DEFAULT_SCENARIO
    text_name = str(name_or_path)
    if is_scenario_name(name_or_path):
        if text_name not in packaged_scenarios():
            raise ScenarioError(f"no packaged scenario {text_name!r}; packaged: "
                                f"{', '.join(packaged_scenarios())} (or give a .toml path)")
        return _packaged_text(text_name)
    file = Path(name_or_path)
    try:
        return file.stem, file.read_text(encoding="utf-8")
    except OSError as exc:
        raise ScenarioError(f"cannot read scenario file {str(file)!r}: {exc.strerror}") from None


def load_scenario(name_or_path: str | Path | None = None) -> Scenario:
    """Load a scenario: a packaged name (``paper``), a TOML file path, or the default.

    A file may hold only some tables or keys: the rest come from the default scenario.
    ScenarioError names the file and the key at fault.
    """
    name, text = scenario_text(name_or_path)
    try:
        return parse_scenario(_toml(name, text), name=name)
    except ScenarioError as exc:
        if str(exc).startswith("scenario "):
            raise
        raise ScenarioError(f"scenario {name!r}: {exc}") from None
