# Rule: the one place the local launcher starts, watches, restarts and stops processes.
# Every child runs in its own session (Ctrl-C reaches only us), its output is prefixed with
# its service name, and all decisions are made on one thread from one event queue.
"""Run a LocalPlan like ``docker compose up``: dependency order, health, restarts, shutdown."""

from __future__ import annotations

import contextlib
import os
import queue
import signal
import subprocess
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from auvwm.live import control
from auvwm.live.health import watch_health
from auvwm.live.localize import LocalPlan, LocalService
from auvwm.live.logs import Printer
from auvwm.live.state import write_state
from wm_server.json_log import log_line

TEAM_LOG_NAME = "team"


def _stdout_to_devnull() -> None:
    """Point stdout and stderr at /dev/null (the service logs still go to their files)."""
    with contextlib.suppress(OSError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        os.close(devnull)


@dataclass(slots=True)
class _Proc:
    """Mutable bookkeeping of one service (only the supervisor thread touches it)."""

    svc: LocalService
    state: str = "waiting"  # waiting, running, restarting, exited, stopped
    health: str = "none"  # none, starting, healthy, unhealthy
    popen: subprocess.Popen[bytes] | None = None
    generation: int = 0
    restarts: int = 0
    started_mono_s: float = 0.0
    started_once: bool = False
    exit_code: int | None = None
    restart_at_mono_s: float | None = None
    health_stop: threading.Event = field(default_factory=threading.Event)
    history: list[dict[str, Any]] = field(default_factory=list)


class TeamFailed(RuntimeError):
    """The team cannot run (a required dependency failed); the message says which."""


class Supervisor:
    """Starts the services of ``plan`` and keeps them running until stopped.

    ``run()`` returns the exit code: that of the ``exit_code_from`` service once it exits
    for good, 0/1 when every service has exited (all zero / not), 130 when stopped by a
    signal, 1 when a dependency failed.
    """

    def __init__(
        self,
        plan: LocalPlan,
        *,
        out: IO[str],
        exit_code_from: str | None = None,
        state_path: Path | None = None,
        state_extra: dict[str, Any] | None = None,
        color: bool = False,
        restart_backoff_s: float = 0.2,
        log_dir: Path | None = None,
        control_dir: Path | None = None,
        clock: Callable[[], float] | None = None,
    ) -> None:
        if exit_code_from is not None and exit_code_from not in plan.services:
            raise TeamFailed(f"exit-code-from names unknown service {exit_code_from!r}")
        self.plan = plan
        self.exit_code_from = exit_code_from
        self.state_path = state_path
        self.state_extra = dict(state_extra or {})
        self.restart_backoff_s = restart_backoff_s
        self.printer = Printer(out, [*plan.services, TEAM_LOG_NAME], color=color,
                               log_dir=log_dir)
        self.control_dir = control_dir  # the run dir whose control/ mailbox we answer
        self.clock = clock  # the team's mission time, for the launcher's log lines
        self._procs = {name: _Proc(plan.services[name]) for name in plan.order}
        # SimpleQueue: its put is reentrant, so a signal handler may call it while the main
        # thread is inside get (queue.Queue takes a lock there: the handler deadlocked)
        self._events: queue.SimpleQueue[tuple[Any, ...]] = queue.SimpleQueue()
        self._failures: list[tuple[float, str, tuple[str, ...]]] = []
        self._stopping = False
        self._stop_reason: str | None = None

    # ------------------------------------------------------------ public API

    def fail_at(self, mission_s: float, vehicle: str, services: tuple[str, ...]) -> None:
        """At mission time ``mission_s`` (the ``clock``), kill ``services`` (everything on
        ``vehicle``) with SIGKILL for good: a failed service is never restarted."""
        if self.clock is None:
            raise TeamFailed("failing a vehicle at a mission time needs the team's clock")
        unknown = [n for n in services if n not in self._procs]
        if unknown or not services:
            raise TeamFailed(f"cannot fail {vehicle}: no services {unknown or '(none)'}")
        self._failures.append((float(mission_s), vehicle, tuple(services)))
        self._failures.sort()

    def _due_failures(self) -> None:
        if not self._failures or self.clock is None:
            return
        now_s = self.clock()
        while self._failures and self._failures[0][0] <= now_s:
            at_s, vehicle, names = self._failures.pop(0)
            self.log("vehicle_failed", "warning", vehicle=vehicle, services=list(names),
                     at_mission_s=at_s)
            for name in names:
                proc = self._procs[name]
                proc.state = "failed"
                proc.health_stop.set()
                proc.health = "none"
                proc.restart_at_mono_s = None
                if proc.popen is not None:
                    with contextlib.suppress(ProcessLookupError):
                        os.killpg(proc.popen.pid, signal.SIGKILL)
            self._write_state()

    def request_stop(self, reason: str = "stop requested") -> None:
        """Ask ``run()`` to shut everything down (safe from a signal handler or thread)."""
        self._events.put(("stop", reason))

    def install_signal_handlers(self) -> None:
        """Stop cleanly on SIGINT, SIGTERM and SIGHUP (the terminal closed; unless nohup
        ignores it); a second one while stopping kills at once. Call from the main thread.
        """

        def handler(signum: int, _frame: object) -> None:
            if signum == signal.SIGHUP:  # the terminal is gone: writing to it would fail
                _stdout_to_devnull()
            if self._stopping:
                self._kill_all()
                return
            self.request_stop(f"received {signal.Signals(signum).name}")

        signal.signal(signal.SIGINT, handler)
        signal.signal(signal.SIGTERM, handler)
        if signal.getsignal(signal.SIGHUP) is not signal.SIG_IGN:
            signal.signal(signal.SIGHUP, handler)

    def run(self) -> int:
        """Run until the team is done or stopped; always stops every child before returning."""
        self.log("team_starting", services=len(self._procs), run_dir=str(self.plan.run_dir))
        code: int | None = None
        try:
            self._write_state()
            while code is None:
                self._start_ready()
                code = self._finished_code()
                if code is not None:
                    break
                try:
                    event = self._events.get(timeout=self._next_timeout_s())
                except queue.Empty:
                    self._due_failures()
                    self._due_restarts()
                    self._answer_control()
                    continue
                code = self._handle(event)
                self._due_failures()
                self._due_restarts()
                self._answer_control()
        except TeamFailed as exc:
            self.log("team_failed", "error", error=str(exc))
            code = 1
        finally:
            self._shutdown()
        self.log("team_exited", code=code)
        self.printer.close()
        return code

    def log(self, event: str, level: str = "info", *, vehicle: str | None = None,
            **fields: Any) -> None:
        """A line of the launcher's own (the log schema), prefixed like a service."""
        mission_s = None
        if self.clock is not None:
            with contextlib.suppress(Exception):
                mission_s = self.clock()
        self.printer.line(TEAM_LOG_NAME, log_line(
            level=level, component="launcher", vehicle=vehicle, event=event,
            mission_s=mission_s, fields=fields))

    # ------------------------------------------------------------ events

    def _handle(self, event: tuple[Any, ...]) -> int | None:
        kind = event[0]
        if kind == "stop":
            self._stop_reason = str(event[1])
            self.log("team_stopping", reason=str(event[1]))
            return 130
        name, generation = event[1], event[2]
        proc = self._procs[name]
        if generation != proc.generation:
            return None  # news about an earlier run of the service
        if kind == "exit":
            return self._on_exit(proc, int(event[3]))
        if kind == "health":
            self._on_health(proc, str(event[3]))
        return None

    def _on_exit(self, proc: _Proc, code: int) -> int | None:
        proc.health_stop.set()
        proc.health = "none"
        proc.exit_code = code
        proc.popen = None
        proc.history.append({"event": "exit", "code": code, "at_epoch_s": time.time()})
        if proc.state == "failed":  # killed for good by a --fail: never restarted
            self.log("service_failed", "warning", service=proc.svc.name, code=code)
            self._write_state()
            return None
        self.log("service_exited", "info" if code == 0 else "warning", service=proc.svc.name,
                 code=code)
        if proc.svc.spec.restart.should_restart(code, proc.restarts):
            delay_s = self.restart_backoff_s * (2 ** min(proc.restarts, 5))
            if time.monotonic() - proc.started_mono_s > 10.0:
                delay_s = self.restart_backoff_s
            proc.state = "restarting"
            proc.health = "none"
            proc.restart_at_mono_s = time.monotonic() + delay_s
            self.log("service_restarting", service=proc.svc.name, delay_s=round(delay_s, 3),
                     restart=proc.svc.spec.restart.mode)
        else:
            proc.state = "exited"
            if proc.svc.name == self.exit_code_from:
                self._write_state()
                return code
        self._write_state()
        return None

    def _on_health(self, proc: _Proc, health: str) -> None:
        if health != proc.health:
            proc.health = health
            self.log("service_health", "warning" if health == "unhealthy" else "info",
                     service=proc.svc.name, health=health)
            self._write_state()

    def _due_restarts(self) -> None:
        now = time.monotonic()
        for proc in self._procs.values():
            if proc.state == "restarting" and proc.restart_at_mono_s is not None \
                    and now >= proc.restart_at_mono_s:
                proc.restarts += 1
                self._spawn(proc)

    def _next_timeout_s(self) -> float:
        cap_s = 1.0 if self.control_dir is None else 0.2  # how soon a request is answered
        due = [p.restart_at_mono_s for p in self._procs.values()
               if p.state == "restarting" and p.restart_at_mono_s is not None]
        if self._failures:
            cap_s = min(cap_s, 0.2)
        if not due:
            return cap_s
        return max(0.0, min(min(due) - time.monotonic(), cap_s))

    # ------------------------------------------------------------ control requests

    def _answer_control(self) -> None:
        if self.control_dir is not None:
            control.answer_pending(self.control_dir, lambda request: control.restart_request(
                request, self._procs, self.restart,
                failed={n for n, p in self._procs.items() if p.state == "failed"}))

    def restart(self, name: str) -> int | None:
        """Stop service ``name`` (its stop signal, grace period), start it again, return
        its new pid. Call on the supervisor's thread (``team restart`` requests arrive there).
        """
        proc = self._procs[name]
        self.log("service_restart_requested", service=name)
        proc.history.append({"event": "restart requested", "at_epoch_s": time.time()})
        proc.health_stop.set()
        if proc.popen is not None:
            self._signal(proc, proc.svc.spec.stop_signal)
            self._reap(proc)
        proc.restarts += 1
        self._spawn(proc)
        return proc.popen.pid if proc.popen is not None else None

    # ------------------------------------------------------------ starting

    def _dependency_ready(self, proc: _Proc) -> bool:
        ready = True
        for dep in proc.svc.spec.depends_on:
            other = self._procs[dep.service]
            if dep.condition == "service_started":
                ok = other.started_once
            elif dep.condition == "service_healthy":
                if other.svc.spec.healthcheck is None:
                    raise TeamFailed(
                        f"{proc.svc.name} waits for {dep.service} to be healthy, "
                        f"but {dep.service} has no healthcheck"
                    )
                ok = other.health == "healthy"
                if other.health == "unhealthy" and dep.required:
                    raise TeamFailed(f"dependency {dep.service} of {proc.svc.name} is unhealthy")
            else:
                ok = other.state == "exited" and other.exit_code == 0
                if other.state == "exited" and other.exit_code != 0 and dep.required:
                    raise TeamFailed(
                        f"dependency {dep.service} of {proc.svc.name} exited with "
                        f"code {other.exit_code}"
                    )
            if other.state == "exited" and not ok and dep.required:
                raise TeamFailed(f"dependency {dep.service} of {proc.svc.name} exited")
            ready = ready and ok
        return ready

    def _start_ready(self) -> None:
        for proc in self._procs.values():
            if proc.state == "waiting" and self._dependency_ready(proc):
                self._spawn(proc)

    def _spawn(self, proc: _Proc) -> None:
        svc = proc.svc
        proc.generation += 1
        proc.health_stop.set()
        proc.health_stop = threading.Event()
        try:
            popen = subprocess.Popen(
                list(svc.argv), cwd=svc.cwd, env=dict(svc.env), stdin=subprocess.DEVNULL,
                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True,
            )
        except OSError as exc:
            raise TeamFailed(f"cannot start {svc.name} ({svc.argv[0]}): {exc}") from exc
        proc.popen = popen
        proc.state = "running"
        proc.started_once = True
        proc.started_mono_s = time.monotonic()
        proc.exit_code = None
        proc.restart_at_mono_s = None
        proc.history.append({"event": "start", "pid": popen.pid, "at_epoch_s": time.time()})
        self.log("service_started", service=svc.name, pid=popen.pid)
        generation = proc.generation
        threading.Thread(
            target=self._pump, args=(svc.name, generation, popen), daemon=True,
            name=f"out-{svc.name}",
        ).start()
        if svc.health_argv is not None and svc.spec.healthcheck is not None:
            proc.health = "starting"
            events = self._events
            name = svc.name

            def report(health: str) -> None:
                events.put(("health", name, generation, health))

            threading.Thread(
                target=watch_health,
                args=(svc.spec.healthcheck, svc.health_argv, svc.cwd, svc.env, proc.health_stop,
                      report),
                daemon=True, name=f"health-{svc.name}",
            ).start()
        self._write_state()

    def _pump(self, name: str, generation: int, popen: subprocess.Popen[bytes]) -> None:
        assert popen.stdout is not None
        for raw in popen.stdout:
            self.printer.line(name, raw.decode("utf-8", errors="replace").rstrip("\r\n"))
        popen.stdout.close()
        code = popen.wait()
        self._events.put(("exit", name, generation, code))

    # ------------------------------------------------------------ finishing

    def _finished_code(self) -> int | None:
        if self.exit_code_from is not None:
            return None
        if any(p.state in ("waiting", "running", "restarting") for p in self._procs.values()):
            return None
        return 0 if all(p.exit_code == 0 for p in self._procs.values()) else 1

    def _shutdown(self) -> None:
        self._stopping = True
        running = {n for n, p in self._procs.items() if p.popen is not None}
        for proc in self._procs.values():
            proc.health_stop.set()
            if proc.state == "restarting":
                proc.state = "stopped"
        while running:
            # stop services nothing still running depends on, dependents first
            wave = [n for n in running if not any(
                d.service == n for m in running for d in self._procs[m].svc.spec.depends_on
            )] or sorted(running)
            for name in wave:
                self._signal(self._procs[name], self._procs[name].svc.spec.stop_signal)
            for name in wave:
                self._reap(self._procs[name])
                running.discard(name)
        self._write_state()

    def _signal(self, proc: _Proc, sig_name: str) -> None:
        if proc.popen is None:
            return
        sig = getattr(signal, sig_name, signal.SIGTERM)
        self.log("service_stopping", service=proc.svc.name, signal=sig_name)
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.popen.pid, sig)

    def _kill_all(self) -> None:
        for proc in self._procs.values():
            if proc.popen is not None:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(proc.popen.pid, signal.SIGKILL)

    def _reap(self, proc: _Proc) -> None:
        popen = proc.popen
        if popen is None:
            return
        try:
            code = popen.wait(timeout=proc.svc.spec.stop_grace_period_s)
        except subprocess.TimeoutExpired:
            self.log("service_killed", "warning", service=proc.svc.name,
                     grace_period_s=proc.svc.spec.stop_grace_period_s)
            with contextlib.suppress(ProcessLookupError):
                os.killpg(popen.pid, signal.SIGKILL)
            code = popen.wait()
        proc.exit_code = code
        proc.state = "stopped"
        proc.health = "none"
        proc.popen = None
        self.log("service_stopped", service=proc.svc.name, code=code)

    # ------------------------------------------------------------ state file

    def snapshot(self) -> dict[str, Any]:
        """The team's state as a JSON-able dict (what ``auvwm team status`` reads)."""
        services: dict[str, Any] = {}
        for name, proc in self._procs.items():
            services[name] = {
                "state": proc.state,
                "health": proc.health,
                "pid": proc.popen.pid if proc.popen is not None else None,
                "restarts": proc.restarts,
                "exit_code": proc.exit_code,
                "listens": {str(k): v for k, v in proc.svc.listens.items()},
                "argv": list(proc.svc.argv),
                "history": proc.history[-20:],
            }
        return {
            **self.state_extra,
            "run_dir": str(self.plan.run_dir),
            "launcher_pid": os.getpid(),
            "stopping": self._stopping,
            "updated_epoch_s": time.time(),
            "services": services,
        }

    def _write_state(self) -> None:
        if self.state_path is not None:
            write_state(self.state_path, self.snapshot())
