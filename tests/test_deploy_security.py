"""The shipped deploy/zenoh configs under real icac-router processes: TLS, mTLS, user-password,
CA rotation, and the access-control policy with a real learner and two real workers.

Certificates are made per test by deploy/certs.sh into tmp_path; configs are the shipped files
with only paths and endpoints replaced (render_zenoh_config).
"""

from __future__ import annotations

import json
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import zenoh
from conftest import Procs, free_tcp_port, metrics, render_zenoh_config, wait_for

from icac.protocol.arrays import Array
from icac.protocol.codec import decode, encode
from icac.protocol.messages import EpisodeMsg, PolicyMsg
from icac.services.config import build_config
from icac.services.episode_log import EpisodeLog

ROOT = Path(__file__).resolve().parents[1]
DEPLOY = ROOT / "deploy"
ZENOH = DEPLOY / "zenoh"
ROUTER = "icac.services.router"
LEARNER = "icac.services.learner_cli"
WORKER = "icac.sim_workers.cli"
TLS = "transport/link/tls"
DOT_TINY = build_config(preset_name="tiny", env="dot", reward="dense", algo="icac", seed=0)
# Little training (the point is the transport): policies change early, runs end in seconds.
LIGHT = {
    "schedule": {"eval_every": 15, "eval_episodes": 3, "publish_every": 2, "metrics_every": 1},
    "transport": {"resend_after_s": 1.0, "max_resend_after_s": 2.0},
    "agent": {"rate": {"min_size": 16, "updates_per_transition": 0.2, "updates_per_episode": 0.0}},
}


def _certs(*args: str) -> None:
    subprocess.run([str(DEPLOY / "certs.sh"), *args], check=True, capture_output=True)


@pytest.fixture
def pki(tmp_path: Path) -> Path:
    """A CA, a router certificate for localhost, clients learner/worker1/worker2, and a rogue CA
    (another authority) with its own worker1."""
    d = tmp_path / "pki"
    _certs("ca", str(d))
    _certs("server", str(d), "router", "localhost")
    for cn in ("learner", "worker1", "worker2"):
        _certs("client", str(d), cn)
    _certs("ca", str(d / "rogue"))
    _certs("client", str(d / "rogue"), "worker1")
    return d


def _router_tls(pki: Path, ca: Path | None = None, **extra: object) -> dict[str, object]:
    return {
        f"{TLS}/root_ca_certificate": str(ca or pki / "ca.pem"),
        f"{TLS}/listen_certificate": str(pki / "router.pem"),
        f"{TLS}/listen_private_key": str(pki / "router.key"),
        **extra,
    }


def _client_tls(ca: Path, cert_dir: Path | None, cn: str | None) -> dict[str, object]:
    """TLS client settings: trust ``ca``; present ``cert_dir/cn.pem`` when ``cn`` is given."""
    tls: dict[str, object] = {f"{TLS}/root_ca_certificate": str(ca)}
    if cn is not None:
        assert cert_dir is not None
        tls[f"{TLS}/connect_certificate"] = str(cert_dir / f"{cn}.pem")
        tls[f"{TLS}/connect_private_key"] = str(cert_dir / f"{cn}.key")
    return tls


def _start_router(procs: Procs, name: str, config: Path, listen: str) -> None:
    procs.start(name, ROUTER, "--zenoh-config", str(config), "--listen", listen)
    wait_for(lambda: "router up" in procs.log(name), 30, f"{name} to start")


def _client_file(tmp_path: Path, template: str, name: str, connect: str, **over: object) -> Path:
    overrides = {"connect/endpoints": [connect], **over}
    return render_zenoh_config(ZENOH / template, tmp_path / f"{name}.json5", overrides)


def _open_client(path: Path) -> zenoh.Session:
    """Open a client session from a config file; fail at once instead of retrying forever."""
    config = zenoh.Config.from_file(str(path))
    config.insert_json5("connect/timeout_ms", "0")
    config.insert_json5("connect/exit_on_failure", "true")
    return zenoh.open(config)


def _refused(path: Path) -> bool:
    try:
        session = _open_client(path)
    except zenoh.ZError:
        return True
    session.close()
    return False


def test_mtls_router_refuses_clients_without_a_valid_certificate(tmp_path, pki, procs):
    port = free_tcp_port()
    router = render_zenoh_config(
        ZENOH / "router-mtls.json5", tmp_path / "r.json5", _router_tls(pki)
    )
    _start_router(procs, "router", router, f"tls/127.0.0.1:{port}")
    url = f"tls/localhost:{port}"
    ca = pki / "ca.pem"

    good = _client_file(
        tmp_path, "client-mtls.json5", "good", url, **_client_tls(ca, pki, "worker1")
    )
    session = _open_client(good)
    session.close()
    wait_for(lambda: "identity worker1" in procs.log("router"), 10, "the router to log worker1")

    no_cert = _client_file(
        tmp_path, "client-tls.json5", "nocert", url, **_client_tls(ca, None, None)
    )
    assert _refused(no_cert), "a client without a certificate was admitted under mTLS"
    rogue = _client_file(
        tmp_path, "client-mtls.json5", "rogue", url, **_client_tls(ca, pki / "rogue", "worker1")
    )
    assert _refused(rogue), "a certificate from another CA was admitted"
    plain = _client_file(tmp_path, "client.json5", "plain", f"tcp/127.0.0.1:{port}")
    assert _refused(plain), "plain TCP was admitted on the TLS port"
    assert "identity worker1" in procs.log("router")


def test_tls_client_checks_the_router_certificate(tmp_path, pki, procs):
    port = free_tcp_port()
    router = render_zenoh_config(ZENOH / "router-tls.json5", tmp_path / "r.json5", _router_tls(pki))
    _start_router(procs, "router", router, f"tls/127.0.0.1:{port}")
    trusting = _client_tls(pki / "ca.pem", None, None)

    ok = _client_file(tmp_path, "client-tls.json5", "ok", f"tls/localhost:{port}", **trusting)
    session = _open_client(ok)  # no client certificate needed without mTLS
    session.close()
    wrong_ca = _client_tls(pki / "rogue" / "ca.pem", None, None)
    other = _client_file(tmp_path, "client-tls.json5", "ca", f"tls/localhost:{port}", **wrong_ca)
    assert _refused(other), "a client accepted a router certificate from another CA"
    # The router's certificate names localhost only: dialling the bare IP must fail the name check.
    by_ip = _client_file(tmp_path, "client-tls.json5", "ip", f"tls/127.0.0.1:{port}", **trusting)
    assert _refused(by_ip), "verify_name_on_connect let a certificate for another name through"


def test_wrong_password_is_refused(tmp_path, endpoint, procs):
    users = tmp_path / "users.txt"
    users.write_text("learner:pw-learner-1\nworker1:pw-worker-1\n")
    router = render_zenoh_config(
        ZENOH / "router-usrpwd.json5",
        tmp_path / "r.json5",
        {"transport/auth/usrpwd/dictionary_file": str(users)},
    )
    _start_router(procs, "router", router, endpoint)

    def client(name: str, user: str, password: str) -> Path:
        auth = {"transport/auth/usrpwd/user": user, "transport/auth/usrpwd/password": password}
        return _client_file(tmp_path, "client-usrpwd.json5", name, endpoint, **auth)

    session = _open_client(client("good", "worker1", "pw-worker-1"))
    session.close()
    wait_for(lambda: "link up" in procs.log("router"), 10, "the router to log the link")
    assert _refused(client("wrong", "worker1", "pw-learner-1")), "a wrong password was admitted"
    assert _refused(client("unknown", "worker9", "pw-worker-1")), "an unknown user was admitted"
    anonymous = _client_file(tmp_path, "client.json5", "anon", endpoint)
    assert _refused(anonymous), "a client without credentials was admitted"


def test_ca_rotation_with_a_bundle_then_the_new_ca_only(tmp_path, pki, procs):
    """docs/deploy.md's rotation: trust old + new CA, move every host to the new CA, drop old."""
    new = tmp_path / "new"
    _certs("ca", str(new))
    _certs("client", str(new), "worker1")
    bundle = tmp_path / "bundle.pem"
    bundle.write_text((pki / "ca.pem").read_text() + (new / "ca.pem").read_text())
    url_port = free_tcp_port()
    url = f"tls/localhost:{url_port}"

    def client(name: str, cert_dir: Path) -> Path:
        tls = _client_tls(pki / "ca.pem", cert_dir, "worker1")  # the router cert is the old CA's
        return _client_file(tmp_path, "client-mtls.json5", name, url, **tls)

    both = render_zenoh_config(
        ZENOH / "router-mtls.json5", tmp_path / "both.json5", _router_tls(pki, ca=bundle)
    )
    _start_router(procs, "router", both, f"tls/127.0.0.1:{url_port}")
    for name, cert_dir in (("old", pki), ("new", new)):
        session = _open_client(client(name, cert_dir))
        session.close()
    procs.signal("router", 15)
    procs.wait("router", 20)

    only_new = render_zenoh_config(
        ZENOH / "router-mtls.json5", tmp_path / "new.json5", _router_tls(pki, ca=new / "ca.pem")
    )
    _start_router(procs, "router2", only_new, f"tls/127.0.0.1:{url_port}")
    session = _open_client(client("new2", new))
    session.close()
    assert _refused(client("old2", pki)), "a certificate of the dropped CA was still admitted"


# ---- access control with the real learner and workers --------------------------------------


def _forged_episode(worker_id: str, seq: int) -> bytes:
    msg = EpisodeMsg(
        worker_id=worker_id,
        worker_kind="sim",
        seq=seq,
        policy_version=0,
        obs=Array.from_numpy(np.zeros((2, *DOT_TINY.obs_shape), dtype=np.uint8)),
        actions=Array.from_numpy(np.zeros((1, 2), dtype=np.float32)),
        rewards=Array.from_numpy(np.zeros(1, dtype=np.float32)),
        terminated=False,
        truncated=True,
        success=False,
        env_steps_per_s=1.0,
    )
    return encode(msg)


def test_acl_lets_the_system_learn_and_drops_forgeries(tmp_path, pki, endpoint, procs):
    port = free_tcp_port()
    url = f"tls/localhost:{port}"
    router = render_zenoh_config(ZENOH / "router-acl.json5", tmp_path / "r.json5", _router_tls(pki))
    _start_router(procs, "router", router, f"tls/127.0.0.1:{port}")
    identity = {
        cn: _client_file(
            tmp_path, "client-mtls.json5", cn, url, **_client_tls(pki / "ca.pem", pki, cn)
        )
        for cn in ("learner", "worker1", "worker2")
    }
    override = tmp_path / "override.json"
    override.write_text(json.dumps(LIGHT))
    run = tmp_path / "run"
    procs.start(
        "learner", LEARNER, "--run-dir", str(run), "--env", "dot", "--preset", "tiny",
        "--episodes", "30", "--config", str(override), "--zenoh-config", str(identity["learner"]),
        "--listen", endpoint,
    )  # fmt: skip
    for cn in ("worker1", "worker2"):
        procs.start(cn, WORKER, "--worker-id", cn, "--zenoh-config", str(identity[cn]))

    # Test-side sessions: worker2's identity watching the policy, worker1's forging and sniffing.
    watcher, forger, sniffer = (
        _open_client(identity[cn]) for cn in ("worker2", "worker1", "worker1")
    )
    policies: list[bytes] = []
    sniffed: list[str] = []
    watcher.declare_subscriber("icac/icac/policy", lambda s: policies.append(s.payload.to_bytes()))
    for key in ("icac/**", "icac/icac/episode/*", "icac/icac/episode/worker2", "icac/icac/ack/*"):
        sniffer.declare_subscriber(key, lambda s: sniffed.append(str(s.key_expr)))
    own_acks: list[str] = []
    sniffer.declare_subscriber("icac/icac/ack/worker1", lambda s: own_acks.append(str(s.key_expr)))
    try:
        wait_for(lambda: len(metrics(run, "episode")) >= 5, 120, "5 stored episodes")
        for _ in range(5):
            forger.put("icac/icac/policy", b"forged-policy")
            forger.put("icac/icac/episode/worker2", _forged_episode("worker2", 999_999))
            time.sleep(0.2)
        assert procs.wait("learner", 300) == 0, procs.log("learner")
    finally:
        for session in (watcher, forger, sniffer):
            session.close()

    episodes = metrics(run, "episode")
    assert len(episodes) == 30
    assert {r["worker"] for r in episodes} == {"worker1", "worker2"}
    for cn in ("worker1", "worker2"):
        versions = [r["policy_version"] for r in episodes if r["worker"] == cn]
        assert max(versions) > 0, f"{cn} never received a policy through the ACL"
    assert [e["episodes"] for e in metrics(run, "eval")] == [15, 30], "test trials were blocked"
    log = EpisodeLog(run)
    try:
        assert all(r.episode.seq != 999_999 for r in log), "worker1 published as worker2"
    finally:
        log.close()
    assert not [e for e in metrics(run, "event") if e["what"] == "rejected"]
    assert policies and all(decode(p, PolicyMsg).version >= 0 for p in policies), (
        "the learner's policies did not reach worker2, or a forged one did"
    )
    assert own_acks, "worker1's identity could not subscribe to its own acks"
    allowed = {"icac/icac/policy", "icac/icac/ack/worker1", "icac/icac/eval/request/worker1"}
    assert set(sniffed) <= allowed, f"worker1's identity eavesdropped on {set(sniffed)}"
