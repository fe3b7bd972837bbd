"""Shared fixtures: Zenoh endpoints on unix sockets, processes that are always ended, waiting."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
import uuid
from collections.abc import Callable, Iterator, Sequence
from importlib.util import module_from_spec, spec_from_file_location
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest
import zenoh

from icac.services.transport import Endpoints, zenoh_config

os.environ.setdefault("MUJOCO_GL", "egl")
# The suite checks the CPU path (exact comparisons included) on any machine, and so do the
# processes it starts; the GPU path is exercised by benchmarks/learner_speed.py --device cuda.
os.environ["CUDA_VISIBLE_DEVICES"] = ""


@pytest.fixture
def endpoint() -> Iterator[str]:
    """A fresh unix-socket Zenoh locator (no port races); short path for the 108-byte limit."""
    path = Path(tempfile.gettempdir()) / f"icac-{uuid.uuid4().hex[:10]}.sock"
    yield f"unixsock-stream/{path}"
    path.unlink(missing_ok=True)


class Procs:
    """Starts `python -m MODULE ...` processes in their own process groups; ends them all."""

    def __init__(self, log_dir: Path) -> None:
        self.log_dir = log_dir
        self.procs: dict[str, subprocess.Popen] = {}

    def start(
        self, name: str, module: str, *args: str, prefix: Sequence[str] = ()
    ) -> subprocess.Popen:
        """``prefix`` runs it through another command, e.g. ``("ip", "netns", "exec", NS)``."""
        log = (self.log_dir / f"{name}.log").open("ab")
        proc = subprocess.Popen(
            [*prefix, sys.executable, "-m", module, *args],
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )
        log.close()
        self.procs[name] = proc
        return proc

    def log(self, name: str) -> str:
        return (self.log_dir / f"{name}.log").read_text(errors="replace")

    def signal(self, name: str, sig: int) -> None:
        proc = self.procs[name]
        if proc.poll() is None:
            os.killpg(proc.pid, sig)

    def wait(self, name: str, timeout: float) -> int:
        try:
            return self.procs[name].wait(timeout=timeout)
        except subprocess.TimeoutExpired as err:
            raise AssertionError(
                f"{name} still running after {timeout}s:\n{self.log(name)}"
            ) from err

    def end_all(self) -> None:
        for proc in self.procs.values():
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGTERM)
        deadline = time.monotonic() + 15
        for proc in self.procs.values():
            try:
                proc.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()


ANALYSIS = Path(__file__).resolve().parents[1] / "analysis"


def write_run_dir(root: Path, name: str, lines: Sequence[dict[str, Any]], **cfg: Any) -> Path:
    """ROOT/NAME as a finished run dir: the tiny preset's reach config (``cfg`` overrides env,
    reward, algo, seed) and ``lines`` as its metrics.jsonl."""
    from icac.services.config import build_config

    run = root / name
    run.mkdir()
    fields = {"env": "reach", "reward": "sparse", "algo": "icac", "seed": 0} | cfg
    (run / "config.json").write_text(build_config(preset_name="tiny", **fields).to_json())
    (run / "metrics.jsonl").write_text("".join(json.dumps(x) + "\n" for x in lines))
    return run


@pytest.fixture
def load_analysis(monkeypatch: pytest.MonkeyPatch) -> Callable[[str], ModuleType]:
    """Imports analysis/NAME.py; its folder is on sys.path for the test (the scripts import
    their sibling modules)."""
    monkeypatch.syspath_prepend(str(ANALYSIS))

    def load(name: str) -> ModuleType:
        spec = spec_from_file_location(name, ANALYSIS / f"{name}.py")
        module = module_from_spec(spec)
        monkeypatch.setitem(sys.modules, name, module)  # dataclasses look their module up
        spec.loader.exec_module(module)
        return module

    return load


@pytest.fixture
def procs(tmp_path: Path) -> Iterator[Procs]:
    p = Procs(tmp_path)
    try:
        yield p
    finally:
        p.end_all()


def wait_for(predicate: Callable[[], object], timeout: float, what: str) -> object:
    """Poll ``predicate`` until it returns something truthy; fail naming ``what``."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.1)
    raise AssertionError(f"timed out after {timeout}s waiting for {what}")


def metrics(run_dir: Path, kind: str | None = None) -> list[dict]:
    path = run_dir / "metrics.jsonl"
    if not path.exists():
        return []
    lines = []
    for line in path.read_text().splitlines():
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:
            continue
        if kind is None or rec["kind"] == kind:
            lines.append(rec)
    return lines


@pytest.fixture
def session_factory() -> Iterator[Callable[..., zenoh.Session]]:
    """Opens test-side Zenoh sessions and closes them all at the end."""
    sessions: list[zenoh.Session] = []

    def open_(listen: tuple[str, ...] = (), connect: tuple[str, ...] = ()) -> zenoh.Session:
        session = zenoh.open(zenoh_config(Endpoints(listen=listen, connect=connect)))
        sessions.append(session)
        return session

    yield open_
    for session in sessions:
        session.close()


def free_tcp_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago (for tls/ endpoints, which need TCP)."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def render_zenoh_config(template: Path, out: Path, overrides: dict[str, Any]) -> Path:
    """Write ``template`` (a Zenoh JSON5 file) to ``out`` with ``{"a/b/c": value}`` overrides.

    Zenoh parses and checks the template, so a broken file fails here with Zenoh's message.
    """
    config = zenoh.Config.from_file(str(template))
    for key, value in overrides.items():
        config.insert_json5(key, json.dumps(value))
    out.write_text(str(config))
    return out
