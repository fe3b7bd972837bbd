"""One learner per run directory: the lock turns a second one away, and goes with its process."""

from __future__ import annotations

import os
import signal
import subprocess
import sys

import pytest
from conftest import wait_for

from icac.services import launcher, run_lock


def test_a_held_run_dir_turns_a_second_holder_away_and_is_free_after(tmp_path):
    run = tmp_path / "run"
    assert run_lock.holder(run) is None
    with run_lock.hold(run):
        assert run_lock.holder(run) == os.getpid()
        busy = f"pid {os.getpid()}.*one learner at a time"
        with pytest.raises(run_lock.RunDirInUse, match=busy), run_lock.hold(run, wait_s=0.1):
            pass
        with pytest.raises(run_lock.RunDirInUse):
            run_lock.check_free(run)
    assert run_lock.holder(run) is None
    run_lock.check_free(run)
    with run_lock.hold(run):  # free again
        pass


def test_the_lock_goes_with_its_process_however_it_ends(tmp_path):
    run = tmp_path / "run"
    code = (
        "import sys, time; from pathlib import Path; from icac.services import run_lock\n"
        "with run_lock.hold(Path(sys.argv[1])):\n    print('held', flush=True); time.sleep(600)\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", code, str(run)], stdout=subprocess.PIPE)
    try:
        assert proc.stdout.readline() == b"held\n"
        assert run_lock.holder(run) == proc.pid
        proc.send_signal(signal.SIGKILL)  # no finally, no cleanup
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.stdout.close()
    wait_for(lambda: run_lock.holder(run) is None, 10, "the lock released by the kernel")


def test_the_learner_and_icac_run_refuse_a_run_dir_in_use(tmp_path, capsys, endpoint):
    run = tmp_path / "run"
    flags = ["--run-dir", str(run), "--env", "dot", "--preset", "tiny"]
    learner = [sys.executable, "-m", "icac.services.learner_cli", *flags, "--listen", endpoint]
    with run_lock.hold(run):
        # a process with a timeout: a learner that did not refuse would wait for workers forever
        done = subprocess.run(learner, capture_output=True, text=True, timeout=120)
        assert done.returncode == 2 and "in use by another learner" in done.stderr
        assert not (run / "config.json").exists()
        assert launcher.main([*flags, "--rerun", "off"]) == 2
        assert "in use by another learner" in capsys.readouterr().err
        assert not (run / "logs").exists()  # refused before any process started
