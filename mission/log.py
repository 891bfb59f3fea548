# Rule: the mission log is plain files: ``mission.json`` (the result) and
# ``values.jsonl`` (every PropertyValue with the time it reached each vehicle). A live
# team's log has one ``values-<vehicle>.jsonl`` per server instead (each file has one
# writer, mission/live_log.py), in the same line format. Replay rebuilds a vehicle's store
# from the log alone, with the real store implementation.
"""Writing, reading and replaying mission logs."""

from __future__ import annotations

import json
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mission.observer import Receipt
from wm_client.model import EntityRef, PropertyValue, Value
from wm_server.store.base import WorldStore

RESULT_FILE = "mission.json"
VALUES_FILE = "values.jsonl"
LIVE_VALUES_GLOB = "values-*.jsonl"


def live_values_file(vehicle: str) -> str:
    """The file a live server of ``vehicle`` appends its values to."""
    return f"values-{vehicle}.jsonl"


class MissionLogError(ValueError):
    """A mission log directory that is missing or does not parse; says which line."""


def encode_value(value: Value) -> Any:
    """A PropertyValue's value as JSON (references as ``{"ref": id}``, vectors as lists)."""
    if isinstance(value, EntityRef):
        return {"ref": value.id}
    if isinstance(value, tuple):
        return list(value)
    return value


def decode_value(data: Any) -> Value:
    """The inverse of :func:`encode_value`."""
    if isinstance(data, dict) and set(data) == {"ref"} and isinstance(data["ref"], str):
        return EntityRef(data["ref"])
    if isinstance(data, list):
        return tuple(float(c) for c in data)
    if isinstance(data, bool | int | float | str):
        return data
    raise MissionLogError(f"cannot decode value {data!r}")


def value_to_json(value: PropertyValue) -> dict[str, Any]:
    """A PropertyValue as a JSON object."""
    return {"entity": value.entity, "prop": value.prop, "value": encode_value(value.value),
            "timestamp_s": value.timestamp_s, "source": value.source, "seq": value.seq}


def value_from_json(data: dict[str, Any]) -> PropertyValue:
    """The inverse of :func:`value_to_json`."""
    return PropertyValue(entity=str(data["entity"]), prop=str(data["prop"]),
                         value=decode_value(data["value"]),
                         timestamp_s=float(data["timestamp_s"]), source=str(data["source"]),
                         seq=int(data["seq"]))


@dataclass(frozen=True, slots=True)
class LogRecord:
    """One line of ``values.jsonl``."""

    vehicle: str
    received_s: float
    value: PropertyValue


def write_log(directory: str | Path, result: dict[str, Any],
              receipts: Iterable[Receipt]) -> Path:
    """Write the result and every receipt under ``directory`` (created); return it. An
    earlier log there is replaced whole: a live log's ``values-*.jsonl`` are removed, or
    replay would mix that mission's values with this one's."""
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    for old in out.glob(LIVE_VALUES_GLOB):
        old.unlink()
    (out / RESULT_FILE).write_text(json.dumps(result, indent=2, sort_keys=True) + "\n",
                                   encoding="utf-8")
    with (out / VALUES_FILE).open("w", encoding="utf-8") as fh:
        for receipt in receipts:
            line = {"vehicle": receipt.vehicle, "received_s": receipt.received_s,
                    **value_to_json(receipt.value)}
            fh.write(json.dumps(line, sort_keys=True) + "\n")
    return out


def value_files(directory: str | Path) -> list[Path]:
    """The value files of a log directory (simulated: one; live: one per vehicle)."""
    folder = Path(directory)
    files = [folder / VALUES_FILE] if (folder / VALUES_FILE).is_file() else []
    files += sorted(folder.glob(LIVE_VALUES_GLOB))
    if not files:
        raise MissionLogError(f"no mission log in {str(folder)!r}: neither {VALUES_FILE} "
                              f"nor {LIVE_VALUES_GLOB}")
    return files


def read_log(directory: str | Path) -> Iterator[LogRecord]:
    """Every record of a log directory, in the order written (file by file)."""
    for file in value_files(directory):
        yield from _read_file(file)


def _read_file(file: Path) -> Iterator[LogRecord]:
    try:
        fh = file.open(encoding="utf-8")
    except OSError as exc:
        raise MissionLogError(f"no mission log at {str(file)!r}: {exc.strerror}") from None
    with fh:
        for number, line in enumerate(fh, start=1):
            if not line.strip():
                continue
            try:
                data = json.loads(line)
                yield LogRecord(str(data["vehicle"]), float(data["received_s"]),
                                value_from_json(data))
            except (ValueError, KeyError, TypeError) as exc:
                raise MissionLogError(f"{file}:{number}: bad record ({exc})") from None


def read_result(directory: str | Path) -> dict[str, Any]:
    """The ``mission.json`` of a log directory."""
    file = Path(directory) / RESULT_FILE
    try:
        data = json.loads(file.read_text(encoding="utf-8"))
    except OSError as exc:
        raise MissionLogError(f"no mission result at {str(file)!r}: {exc.strerror}") from None
    except ValueError as exc:
        raise MissionLogError(f"{file} is not JSON: {exc}") from None
    if not isinstance(data, dict):
        raise MissionLogError(f"{file} does not hold a JSON object")
    return data


def replay_into(store: WorldStore, directory: str | Path, vehicle: str, at_s: float) -> int:
    """Load into ``store`` every value that had reached ``vehicle`` by ``at_s``.

    Returns how many values were loaded; MissionLogError if the vehicle never appears.
    """
    values: list[PropertyValue] = []
    vehicles: set[str] = set()
    for record in read_log(directory):
        vehicles.add(record.vehicle)
        if record.vehicle == vehicle and record.received_s <= at_s:
            values.append(record.value)
    if vehicle not in vehicles:
        raise MissionLogError(
            f"vehicle {vehicle!r} is not in the log; vehicles: {', '.join(sorted(vehicles))}")
    return store.add(values)


def store_snapshot(store: WorldStore) -> dict[str, dict[str, dict[str, Any]]]:
    """Entity -> property -> its latest value as JSON: the state a world model shows."""
    entities = sorted({pv.entity for pv in store.iter_all()})
    out: dict[str, dict[str, dict[str, Any]]] = {}
    for entity in entities:
        latest = store.latest_of_entity(entity)
        out[entity] = {prop: value_to_json(pv) for prop, pv in sorted(latest.items())}
    return out
