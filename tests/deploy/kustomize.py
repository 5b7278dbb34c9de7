"""A small kustomize renderer, for rendering deploy/kubernetes without kubectl.

CI has only ``pip install -e ".[test]"``: kubectl is a Debian package and no PyPI package
ships kustomize itself, so the suite renders the overlays here with PyYAML. It supports
exactly what deploy/kubernetes uses -- ``resources`` (files and kustomization folders),
``namespace``, ``images`` and ``patches`` with a ``path`` (strategic merge: maps merged,
lists of named items merged by ``name``, other lists replaced) -- and refuses any other
field, so a new kustomize feature in the manifests fails the test instead of rendering
wrong. Where kubectl is installed, tests/deploy/test_kubernetes.py checks that this
renders the same objects as ``kubectl kustomize``.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import yaml

SUPPORTED = {"apiVersion", "kind", "resources", "namespace", "images", "patches"}
CLUSTER_SCOPED = {"Namespace", "ClusterRole", "ClusterRoleBinding", "PriorityClass", "StorageClass",
                  "IngressClass", "CustomResourceDefinition", "PersistentVolume"}


class KustomizeError(ValueError):
    pass


def render(folder: Path) -> list[dict]:
    """The objects of the kustomization in ``folder``, as ``kubectl kustomize`` builds them."""
    kfile = folder / "kustomization.yaml"
    k = yaml.safe_load(kfile.read_text()) or {}
    unknown = set(k) - SUPPORTED
    if unknown:
        raise KustomizeError(f"{kfile}: fields this renderer does not support: {sorted(unknown)}")
    objects: list[dict] = []
    for res in k.get("resources", []):
        path = folder / res
        if path.is_dir():
            objects.extend(render(path))
        else:
            objects.extend(d for d in yaml.safe_load_all(path.read_text()) if d)
    for p in k.get("patches", []):
        if set(p) != {"path"}:
            raise KustomizeError(f"{kfile}: only patches with a path are supported, got {p}")
        for patch in yaml.safe_load_all((folder / p["path"]).read_text()):
            target = _find(objects, patch["kind"], patch["metadata"]["name"], kfile)
            merged = merge(target, patch)
            target.clear()
            target.update(merged)
    for image in k.get("images", []):
        for obj in objects:
            for c in _containers(obj):
                name, _, tag = c["image"].partition(":")
                if name == image["name"]:
                    c["image"] = f"{image.get('newName', name)}:{image.get('newTag', tag)}".rstrip(":")
    if "namespace" in k:
        for obj in objects:
            if obj["kind"] not in CLUSTER_SCOPED:
                obj["metadata"]["namespace"] = k["namespace"]
    return objects


def _find(objects: list[dict], kind: str, name: str, where: Path) -> dict:
    for obj in objects:
        if obj["kind"] == kind and obj["metadata"]["name"] == name:
            return obj
    raise KustomizeError(f"{where}: a patch targets {kind}/{name}, which no resource defines")


def _containers(obj: dict) -> list[dict]:
    spec = obj.get("spec", {}).get("template", {}).get("spec", {})
    return [*spec.get("containers", []), *spec.get("initContainers", [])]


def merge(base: Any, patch: Any) -> Any:
    """Strategic merge of ``patch`` into a copy of ``base``."""
    if isinstance(base, dict) and isinstance(patch, dict):
        out = copy.deepcopy(base)
        for key, value in patch.items():
            out[key] = merge(base[key], value) if key in base else copy.deepcopy(value)
        return out
    if (isinstance(base, list) and isinstance(patch, list) and base and patch
            and all(isinstance(x, dict) and "name" in x for x in base + patch)):
        out = copy.deepcopy(base)
        for item in patch:
            for i, existing in enumerate(out):
                if existing["name"] == item["name"]:
                    out[i] = merge(existing, item)
                    break
            else:
                out.append(copy.deepcopy(item))
        return out
    return copy.deepcopy(patch)
