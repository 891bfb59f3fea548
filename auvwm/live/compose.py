# Rule: a Compose file becomes plain frozen values here, and nothing else. Variable
# interpolation follows the Compose specification; anything this launcher cannot honour
# is a ComposeError naming the service and field, never silently ignored.
"""Parse a ``docker-compose.yml`` into the service specs the local launcher runs."""

from __future__ import annotations

import shlex
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from auvwm.live.compose_keys import (
    CONTAINER_ONLY_KEYS,
    DEPENDENCY_KEYS,
    HEALTHCHECK_KEYS,
    SECRET_ENTRY_KEYS,
    SERVICE_KEYS,
    TOP_LEVEL_KEYS,
    VOLUME_ENTRY_KEYS,
    active_profiles,
    declared_names,
    is_active,
    read_env_files,
    refuse_true,
    refuse_unknown,
    service_profiles,
)
from auvwm.live.interpolation import ComposeError, interpolate, interpolate_tree, parse_duration_s

__all__ = ["ComposeError", "ComposeProject", "Dependency", "HealthCheck", "Mount",
           "RestartPolicy", "ServiceSpec", "interpolate", "load_compose", "parse_compose",
           "parse_duration_s", "start_order"]


CONDITIONS = ("service_started", "service_healthy", "service_completed_successfully")
RESTART_MODES = ("no", "always", "on-failure", "unless-stopped")
SECRETS_DIR = "/run/secrets"


@dataclass(frozen=True, slots=True)
class HealthCheck:
    """A service's health check: ``test`` is an argv run every ``interval_s``.

    ``start_interval_s`` is the period used until the first success (the Compose
    ``start_interval``).
    """

    test: tuple[str, ...]
    interval_s: float = 30.0
    timeout_s: float = 30.0
    retries: int = 3
    start_period_s: float = 0.0
    start_interval_s: float = 1.0


@dataclass(frozen=True, slots=True)
class RestartPolicy:
    """Compose ``restart``: ``no``, ``always``, ``on-failure[:max]`` or ``unless-stopped``."""

    mode: str = "no"
    max_retries: int | None = None

    def should_restart(self, exit_code: int, restarts_so_far: int) -> bool:
        """Whether a service that exited with ``exit_code`` (not stopped by us) restarts."""
        if self.max_retries is not None and restarts_so_far >= self.max_retries:
            return False
        if self.mode in ("always", "unless-stopped"):
            return True
        if self.mode == "on-failure":
            return exit_code != 0
        return False


@dataclass(frozen=True, slots=True)
class Dependency:
    """One ``depends_on`` entry."""

    service: str
    condition: str = "service_started"
    required: bool = True


@dataclass(frozen=True, slots=True)
class Mount:
    """A path the service sees: a named volume, a bind mount, or a secret file."""

    kind: str  # "volume" | "bind" | "secret"
    source: str
    target: str


@dataclass(frozen=True, slots=True)
class ServiceSpec:
    """What the launcher needs to know about one service."""

    name: str
    command: tuple[str, ...]
    environment: Mapping[str, str] = field(default_factory=dict)
    depends_on: tuple[Dependency, ...] = ()
    healthcheck: HealthCheck | None = None
    restart: RestartPolicy = RestartPolicy()
    mounts: tuple[Mount, ...] = ()
    networks: tuple[str, ...] = ()
    network_mode: str | None = None  # e.g. "service:proxy": shares that service's stack
    stop_grace_period_s: float = 10.0
    stop_signal: str = "SIGTERM"


@dataclass(frozen=True, slots=True)
class ComposeProject:
    """A parsed compose file: services, top-level volumes and secrets, ``x-auvwm`` values."""

    name: str
    base_dir: Path
    services: Mapping[str, ServiceSpec]
    volumes: tuple[str, ...]
    secrets: Mapping[str, Path]
    extensions: Mapping[str, Any]
    inactive: tuple[str, ...] = ()  # services left out: none of their profiles is active


# ----------------------------------------------------------------- services


def _argv(value: object, where: str) -> tuple[str, ...]:
    if value is None:
        return ()
    if isinstance(value, str):
        return tuple(shlex.split(value))
    if isinstance(value, list) and all(isinstance(v, str | int | float) for v in value):
        return tuple(str(v) for v in value)
    raise ComposeError(f"{where}: expected a string or a list of strings, got {value!r}")


def _environment(value: object, where: str) -> dict[str, str]:
    if value is None:
        return {}
    if isinstance(value, dict):
        return {str(k): "" if v is None else str(v) for k, v in value.items()}
    if isinstance(value, list):
        out: dict[str, str] = {}
        for item in value:
            key, _, val = str(item).partition("=")
            out[key] = val
        return out
    raise ComposeError(f"{where}: expected a mapping or a list of KEY=VALUE")


def _depends_on(value: object, services: set[str], inactive: set[str],
                where: str) -> tuple[Dependency, ...]:
    if value is None:
        return ()
    deps: list[Dependency] = []
    if isinstance(value, list):
        deps = [Dependency(str(name)) for name in value]
    elif isinstance(value, dict):
        for name, spec in value.items():
            spec = spec or {}
            if not isinstance(spec, dict):
                raise ComposeError(f"{where}.{name}: expected a mapping")
            refuse_unknown(spec, DEPENDENCY_KEYS | {"restart"}, f"{where}.{name}")
            refuse_true(spec, ("restart",), f"{where}.{name}")
            condition = spec.get("condition", "service_started")
            if condition not in CONDITIONS:
                raise ComposeError(f"{where}.{name}: unknown condition {condition!r}")
            deps.append(Dependency(str(name), condition, bool(spec.get("required", True))))
    else:
        raise ComposeError(f"{where}: expected a list or a mapping")
    kept: list[Dependency] = []
    for dep in deps:
        if dep.service in inactive:
            if dep.required:
                raise ComposeError(
                    f"{where}: depends on {dep.service!r}, which is in a profile that is not "
                    "active (activate it with --profile or COMPOSE_PROFILES)")
            continue
        if dep.service not in services:
            raise ComposeError(f"{where}: depends on unknown service {dep.service!r}")
        kept.append(dep)
    return tuple(kept)


def _healthcheck(value: object, where: str) -> HealthCheck | None:
    if value is None:
        return None
    if not isinstance(value, dict):
        raise ComposeError(f"{where}: expected a mapping")
    refuse_unknown(value, HEALTHCHECK_KEYS, where)
    if value.get("disable"):
        return None
    test = value.get("test")
    if isinstance(test, str):
        argv: tuple[str, ...] = ("sh", "-c", test)
    else:
        parts = _argv(test, f"{where}.test")
        if not parts or parts[0] == "NONE":
            return None
        if parts[0] == "CMD":
            argv = parts[1:]
        elif parts[0] == "CMD-SHELL":
            argv = ("sh", "-c", " ".join(parts[1:]))
        else:
            raise ComposeError(f"{where}.test: must start with CMD, CMD-SHELL or NONE")
    if not argv:
        raise ComposeError(f"{where}.test: empty command")

    def dur(key: str, default_s: float) -> float:
        return parse_duration_s(value[key], f"{where}.{key}") if key in value else default_s

    retries = value.get("retries", 3)
    if not isinstance(retries, int) or retries < 1:
        raise ComposeError(f"{where}.retries: expected a positive integer, got {retries!r}")
    interval_s = dur("interval", 30.0)
    return HealthCheck(
        test=argv, interval_s=interval_s, timeout_s=dur("timeout", 30.0), retries=retries,
        start_period_s=dur("start_period", 0.0),
        start_interval_s=dur("start_interval", dur("x-start-interval", min(interval_s, 1.0))),
    )


def _restart(value: object, where: str) -> RestartPolicy:
    if value is None:
        return RestartPolicy()
    text = str(value)
    mode, _, count = text.partition(":")
    if mode not in RESTART_MODES:
        raise ComposeError(f"{where}: unknown restart policy {text!r}")
    if count:
        if mode != "on-failure" or not count.isdigit():
            raise ComposeError(f"{where}: a retry count is only valid as 'on-failure:N'")
        return RestartPolicy(mode, int(count))
    return RestartPolicy(mode)


def _mounts(
    svc: dict[str, Any], volumes: tuple[str, ...], secrets: Mapping[str, Path], where: str
) -> tuple[Mount, ...]:
    mounts: list[Mount] = []
    for item in svc.get("volumes") or []:
        if isinstance(item, str):
            parts = item.split(":")
            if len(parts) < 2:
                raise ComposeError(f"{where}.volumes: anonymous volume {item!r} is not supported")
            source, target = parts[0], parts[1]
        elif isinstance(item, dict):
            refuse_unknown(item, VOLUME_ENTRY_KEYS | {"read_only"}, f"{where}.volumes[]")
            refuse_true(item, ("read_only",), f"{where}.volumes[]")
            if item.get("type", "volume") not in ("volume", "bind"):
                raise ComposeError(f"{where}.volumes[].type: {item['type']!r} is not supported "
                                   "by the local launcher (auvwm team up); it implements "
                                   "bind, volume")
            source, target = str(item.get("source", "")), str(item.get("target", ""))
        else:
            raise ComposeError(f"{where}.volumes: bad entry {item!r}")
        if not source or not target:
            raise ComposeError(f"{where}.volumes: entry {item!r} needs a source and a target")
        if source.startswith((".", "/", "~")):
            mounts.append(Mount("bind", source, target))
        elif source in volumes:
            mounts.append(Mount("volume", source, target))
        else:
            raise ComposeError(f"{where}.volumes: {source!r} is not a declared volume")
    for item in svc.get("secrets") or []:
        if isinstance(item, str):
            source, target = item, item
        elif isinstance(item, dict):
            refuse_unknown(item, SECRET_ENTRY_KEYS, f"{where}.secrets[]")
            source = str(item.get("source", ""))
            target = str(item.get("target", source))
        else:
            raise ComposeError(f"{where}.secrets: bad entry {item!r}")
        if source not in secrets:
            raise ComposeError(f"{where}.secrets: {source!r} is not a declared file secret")
        if not target.startswith("/"):
            target = f"{SECRETS_DIR}/{target}"
        mounts.append(Mount("secret", source, target))
    return tuple(mounts)


def _network_mode(value: object, services: set[str], where: str) -> str | None:
    if value is None:
        return None
    # Locally every process shares one loopback: sharing another service's network stack
    # (or the host's) is what happens anyway; "none" or a bridge of its own cannot be had.
    mode = str(value)
    kind, sep, other = mode.partition(":")
    if kind == "service" and sep:
        if other not in services:
            raise ComposeError(f"{where}: names unknown service {other!r}")
    elif mode != "host":
        raise ComposeError(f"{where}: {mode!r} is not supported by the local launcher "
                           "(auvwm team up); it implements service:NAME and host")
    return mode


def _service(
    name: str, svc: dict[str, Any], services: set[str], inactive: set[str],
    volumes: tuple[str, ...], secrets: Mapping[str, Path], base_dir: Path, env: Mapping[str, str],
) -> ServiceSpec:
    where = f"services.{name}"
    refuse_unknown(svc, SERVICE_KEYS | CONTAINER_ONLY_KEYS, where)
    command = _argv(svc.get("entrypoint"), f"{where}.entrypoint") + _argv(
        svc.get("command"), f"{where}.command"
    )
    if not command:
        raise ComposeError(f"{where}: needs a command (the image's default is not known here)")
    networks_value = svc.get("networks") or []
    networks = tuple(str(n) for n in (
        networks_value if isinstance(networks_value, list) else networks_value.keys()
    ))
    return ServiceSpec(
        name=name,
        command=command,
        environment={
            **read_env_files(svc.get("env_file"), base_dir, env, f"{where}.env_file"),
            **_environment(svc.get("environment"), f"{where}.environment"),
        },
        depends_on=_depends_on(svc.get("depends_on"), services, inactive,
                               f"{where}.depends_on"),
        healthcheck=_healthcheck(svc.get("healthcheck"), f"{where}.healthcheck"),
        restart=_restart(svc.get("restart"), f"{where}.restart"),
        mounts=_mounts(svc, volumes, secrets, where),
        networks=networks,
        network_mode=_network_mode(svc.get("network_mode"), services, f"{where}.network_mode"),
        stop_grace_period_s=parse_duration_s(
            svc.get("stop_grace_period", "10s"), f"{where}.stop_grace_period"
        ),
        stop_signal=str(svc.get("stop_signal", "SIGTERM")),
    )


def parse_compose(doc: object, base_dir: Path, env: Mapping[str, str],
                  profiles: tuple[str, ...] = ()) -> ComposeProject:
    """Build a ComposeProject from a loaded YAML document, interpolating ``env``.

    Services with ``profiles`` run only when one of them is active (``profiles`` here, or
    ``COMPOSE_PROFILES`` in ``env``); every key the launcher does not implement is refused.
    """
    if not isinstance(doc, dict):
        raise ComposeError("top level: expected a mapping")
    refuse_unknown(doc, TOP_LEVEL_KEYS, "")
    extensions = {k: v for k, v in doc.items() if isinstance(k, str) and k.startswith("x-")}
    body: dict[str, Any] = interpolate_tree(
        {k: v for k, v in doc.items() if k not in extensions}, env, ""
    )
    raw_services = body.get("services")
    if not isinstance(raw_services, dict) or not raw_services:
        raise ComposeError("services: expected a non-empty mapping")
    volumes = declared_names(body, "volumes")
    secrets: dict[str, Path] = {}
    for sname, sspec in (body.get("secrets") or {}).items():
        if not isinstance(sspec, dict) or "file" not in sspec:
            raise ComposeError(f"secrets.{sname}: only file secrets are supported")
        refuse_unknown(sspec, ("file",), f"secrets.{sname}")
        secrets[str(sname)] = (base_dir / str(sspec["file"])).resolve()
    active = active_profiles(env, profiles)
    inactive: set[str] = set()
    declared: set[str] = set()
    for name, svc in raw_services.items():
        if not isinstance(svc, dict):
            raise ComposeError(f"services.{name}: expected a mapping")
        declared.update(service_profiles(svc, f"services.{name}"))
        if not is_active(service_profiles(svc, f"services.{name}"), active):
            inactive.add(str(name))
    for given in profiles:  # a typo in a flag would otherwise start the team without it
        if given != "*" and given not in declared:
            raise ComposeError(f"--profile {given}: no service of the compose file is in that "
                               f"profile (profiles: {', '.join(sorted(declared)) or 'none'})")
    names = set(raw_services) - inactive
    if not names:
        raise ComposeError("services: every service is in an inactive profile")
    services = {
        str(name): _service(str(name), svc, names, inactive, volumes, secrets, base_dir, env)
        for name, svc in raw_services.items() if name in names
    }
    project = ComposeProject(
        name=str(body.get("name") or base_dir.name), base_dir=base_dir,
        services=services, volumes=volumes, secrets=secrets,
        extensions=interpolate_tree(extensions, env, ""), inactive=tuple(sorted(inactive)),
    )
    start_order(project)  # reject dependency cycles early
    return project


def load_compose(path: Path, env: Mapping[str, str],
                 profiles: tuple[str, ...] = ()) -> ComposeProject:
    """Read and parse the compose file at ``path`` (``profiles``: the active ones)."""
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ComposeError(f"cannot read {path}: {exc}") from exc
    except yaml.YAMLError as exc:
        raise ComposeError(f"{path} is not valid YAML: {exc}") from exc
    return parse_compose(doc, path.resolve().parent, env, profiles)


def start_order(project: ComposeProject) -> list[str]:
    """Service names so that every service comes after its dependencies (stable by name)."""
    order: list[str] = []
    state: dict[str, int] = {}  # 1 visiting, 2 done

    def visit(name: str, path: tuple[str, ...]) -> None:
        if state.get(name) == 2:
            return
        if state.get(name) == 1:
            raise ComposeError(f"dependency cycle: {' -> '.join((*path, name))}")
        state[name] = 1
        for dep in sorted(project.services[name].depends_on, key=lambda d: d.service):
            visit(dep.service, (*path, name))
        state[name] = 2
        order.append(name)

    for name in sorted(project.services):
        visit(name, ())
    return order

