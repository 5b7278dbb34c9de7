"""deploy/compose: the replicas and the balancer settings that keep requests from being
lost (the ones scripts/replicas_test.sh measures) are in the Compose files too."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest
import yaml

REPO = Path(__file__).resolve().parents[2]
COMPOSE = REPO / "deploy" / "compose"
NO_LOSS = (
    "option http-buffer-request",
    "retries 3",
    "option redispatch 1",
    "retry-on conn-failure empty-response response-timeout",
    "balance leastconn",
    "http-check send meth GET uri /readyz",
    "observe layer4 error-limit 1 on-error mark-down",
    "tune.bufsize 262144",
)


@pytest.mark.parametrize("path", [COMPOSE / "haproxy.cfg", REPO / "scripts" / "replicas_test.sh"])
def test_the_no_loss_settings_are_in_every_haproxy_config(path):
    text = " ".join(path.read_text().split())
    for setting in NO_LOSS:
        assert setting in text, f"{path.name} lacks {setting!r}"


def test_compose_runs_one_worker_per_replica_with_a_drain():
    doc = yaml.safe_load((COMPOSE / "compose.yaml").read_text())
    replicas = {k: v for k, v in doc["services"].items() if k.startswith("eye-")}
    assert len(replicas) >= 2
    for svc in replicas.values():
        cmd = svc["command"]
        assert cmd[:2] == ["digital-eye", "serve"] and cmd[cmd.index("--workers") + 1] == "1"
        drain, graceful = int(cmd[cmd.index("--drain-delay") + 1]), int(cmd[cmd.index("--graceful-timeout") + 1])
        assert drain + graceful < int(svc["stop_grace_period"].rstrip("s"))
        assert svc["read_only"] is True
    cfg = (COMPOSE / "haproxy.cfg").read_text()
    for name in replicas:
        assert f"server {name} {name}:8000" in cfg
    assert doc["services"]["lb"]["ports"] == ["127.0.0.1:8000:8000"]


@pytest.mark.skipif(shutil.which("haproxy") is None and not Path("/usr/sbin/haproxy").exists(),
                    reason="haproxy not installed (Debian's haproxy checks the file)")
def test_haproxy_accepts_the_compose_config():
    exe = shutil.which("haproxy") or "/usr/sbin/haproxy"
    r = subprocess.run([exe, "-c", "-f", str(COMPOSE / "haproxy.cfg")], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stdout + r.stderr
