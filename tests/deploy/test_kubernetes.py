"""deploy/kubernetes (issue 13, item 1): every rendered manifest of the base and of each
overlay passes kubernetes-validate --strict for Kubernetes 1.37, and follows the
conventions docs/deploy.md gives (one worker per pod, probes, preStop, no CPU limit,
non-root, read-only root file system, HPA and PDB on the Deployment's pods)."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import kubernetes_validate
import pytest
import yaml

from tests.deploy.kustomize import KustomizeError, render

REPO = Path(__file__).resolve().parents[2]
KUSTOMIZE = REPO / "deploy" / "kubernetes"
K8S_VERSION = "1.37.0"
TARGETS = ["base", "overlays/small", "overlays/production"]


def _key(obj: dict) -> tuple[str, str]:
    return obj["kind"], obj["metadata"]["name"]


@pytest.fixture(scope="module", params=TARGETS)
def rendered(request) -> tuple[str, dict]:
    return request.param, {_key(o): o for o in render(KUSTOMIZE / request.param)}


def test_every_overlay_is_in_the_list():
    overlays = {f"overlays/{p.name}" for p in (KUSTOMIZE / "overlays").iterdir() if p.is_dir()}
    assert overlays == set(TARGETS) - {"base"}


def test_every_rendered_manifest_passes_strict_validation(rendered):
    name, objects = rendered
    assert objects
    for obj in objects.values():
        kubernetes_validate.validate(obj, K8S_VERSION, strict=True)  # raises on any error


def test_strict_validation_catches_a_misspelled_field(rendered):
    _, objects = rendered
    bad = yaml.safe_load(yaml.safe_dump(objects["Deployment", "digital-eye"]))
    bad["spec"]["template"]["spec"]["containers"][0]["readinesProbe"] = bad["spec"]["template"]["spec"]["containers"][0].pop("readinessProbe")
    with pytest.raises(kubernetes_validate.ValidationError):
        kubernetes_validate.validate(bad, K8S_VERSION, strict=True)


def test_the_deployment_follows_the_conventions(rendered):
    name, objects = rendered
    kinds = {k for k, _ in objects}
    assert {"Deployment", "Service", "HorizontalPodAutoscaler", "PodDisruptionBudget", "ConfigMap"} <= kinds
    dep = objects["Deployment", "digital-eye"]
    pod = dep["spec"]["template"]["spec"]
    (c,) = pod["containers"]
    assert c["command"][:2] == ["digital-eye", "serve"] and c["command"][c["command"].index("--workers") + 1] == "1"
    graceful = int(c["command"][c["command"].index("--graceful-timeout") + 1])
    pre_stop = c["lifecycle"]["preStop"]["sleep"]["seconds"]
    assert pre_stop + graceful < pod["terminationGracePeriodSeconds"]  # exits before SIGKILL
    for probe in ("startupProbe", "readinessProbe", "livenessProbe"):
        assert c[probe]["timeoutSeconds"] > 1
    assert c["readinessProbe"]["httpGet"]["path"] == "/readyz"
    assert c["livenessProbe"]["httpGet"]["path"] == "/healthz"
    res = c["resources"]
    assert "cpu" in res["requests"] and "memory" in res["limits"] and "cpu" not in res.get("limits", {})
    assert pod["securityContext"]["runAsNonRoot"] and pod["securityContext"]["runAsUser"] != 0
    assert c["securityContext"]["readOnlyRootFilesystem"] and not c["securityContext"]["allowPrivilegeEscalation"]
    assert dep["spec"]["strategy"]["rollingUpdate"]["maxUnavailable"] == 0
    config = objects["ConfigMap", "digital-eye"]["data"]
    assert config["OMP_NUM_THREADS"] == "1" and config["DIGITAL_EYE_WORKERS"] == "1"
    from service.settings import Settings

    Settings(**{k[len("DIGITAL_EYE_"):].lower(): v for k, v in config.items() if k.startswith("DIGITAL_EYE_")})
    labels = dep["spec"]["selector"]["matchLabels"]
    assert objects["Service", "digital-eye"]["spec"]["selector"] == labels
    assert objects["PodDisruptionBudget", "digital-eye"]["spec"]["selector"]["matchLabels"] == labels
    assert objects["HorizontalPodAutoscaler", "digital-eye"]["spec"]["scaleTargetRef"]["name"] == "digital-eye"
    if name != "base":
        assert {o["metadata"].get("namespace") for (k, _), o in objects.items() if k != "Namespace"} != {None}


def test_the_renderer_refuses_what_it_does_not_know(tmp_path):
    (tmp_path / "kustomization.yaml").write_text("resources: []\ncommonLabels: {a: b}\n")
    with pytest.raises(KustomizeError, match="commonLabels"):
        render(tmp_path)


@pytest.mark.skipif(shutil.which("kubectl") is None, reason="kubectl not installed (Debian's kubectl renders kustomize)")
@pytest.mark.parametrize("target", TARGETS)
def test_the_renderer_matches_kubectl_kustomize(target):
    out = subprocess.run(["kubectl", "kustomize", str(KUSTOMIZE / target)], capture_output=True, text=True,
                         check=True, timeout=120).stdout
    theirs = {_key(o): o for o in yaml.safe_load_all(out) if o}
    ours = {_key(o): o for o in render(KUSTOMIZE / target)}
    assert ours == theirs
