"""icac-run: progress lines, a clean stop on Ctrl-C, and no process left behind."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

from conftest import metrics, wait_for

from icac.services.launcher import Progress


def _processes_mentioning(text: str) -> list[str]:
    """Command lines of running processes that contain ``text`` (this test's endpoint)."""
    found = []
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            cmdline = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue
        if text in cmdline:
            found.append(f"{pid}: {cmdline}")
    return found


def test_ctrl_c_stops_the_learner_and_every_worker(tmp_path, endpoint):
    run = tmp_path / "run"
    out = (tmp_path / "icac-run.out").open("wb")
    argv = [sys.executable, "-m", "icac.services.launcher", "--workers", "2", "--episodes",
            "100000", "--env", "dot", "--preset", "tiny", "--run-dir", str(run), "--rerun", "off",
            "--progress-every", "1", "--listen", endpoint]  # fmt: skip
    launcher = subprocess.Popen(argv, stdout=out, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        wait_for(lambda: len(metrics(run, "episode")) >= 10, 240, "10 stored episodes")
        assert len(_processes_mentioning(endpoint)) == 4  # launcher, learner, two workers
        launcher.send_signal(signal.SIGINT)  # Ctrl-C
        assert launcher.wait(timeout=90) == 130
    finally:
        if launcher.poll() is None:
            os.killpg(launcher.pid, signal.SIGKILL)
        out.close()
    assert _processes_mentioning(endpoint) == []
    text = (tmp_path / "icac-run.out").read_text()
    assert "episodes " in text and "stopped by signal" in text and "--resume" in text
    checkpoints = [e for e in metrics(run, "event") if e["what"] == "checkpoint"]
    assert checkpoints, "the learner did not checkpoint on its way out"


def test_the_progress_line_shows_how_many_updates_behind_the_acting_policy_was(tmp_path):
    records = [
        {"kind": "episode", "episodes": 1, "policy_version": 0, "updates": 0, "success": True},
        {"kind": "episode", "episodes": 2, "policy_version": 3, "updates": 8, "success": False},
        {"kind": "update", "updates": 8},
    ]
    path = tmp_path / "metrics.jsonl"
    path.write_text("".join(json.dumps(r) + "\n" for r in records))
    progress = Progress()
    progress.read(path)
    line = progress.line(12.0, 100)
    assert "episodes 2/100" in line and "success(last 2)  50.0%" in line
    assert line.endswith("policy lag 2.5")  # (0 + 5) / 2
    old = tmp_path / "old.jsonl"  # a run from before episode lines carried the updates
    old_record = {k: v for k, v in records[0].items() if k != "updates"}
    old.write_text(json.dumps(old_record) + "\n")
    progress = Progress()
    progress.read(old)
    assert "policy lag" not in progress.line(1.0, 100)
