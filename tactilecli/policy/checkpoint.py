"""Run folder I/O for policies: config JSON, safetensors weights, resume checkpoints.

``RUN/config.json``                 resolved PolicyConfig + normaliser + data/rep provenance
``RUN/model.safetensors``           final weights (``model.*``)
``RUN/metrics.json``                ``{"kind": "train-policy", "epochs": [...]}``
``RUN/context.safetensors``        text anchors per axis (text/oracle runs), float32 (n_classes, E)
``RUN/checkpoints/last.safetensors`` weights (``model.*``) + Adam state (``optim.<i>.<name>``)
``RUN/checkpoints/last.json``       ``{"epoch", "param_groups", "metrics"}`` (a readable copy)

Every file is written under a ``<name>.partial-<pid>`` name and renamed (:mod:`tactilecli.jsonio`), so a killed run leaves either the
previous checkpoint or the new one, never half of one. The resume state (epoch, Adam's param
groups, metrics) also travels inside ``last.safetensors``'s metadata, and resume reads it from
there: a kill between the two renames cannot pair one epoch's weights with another's epoch
number. Nothing is pickled.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import torch
from safetensors import safe_open
from safetensors.torch import load_file, save_file

from tactilecli.errors import ModelError
from tactilecli.features.normalizer import Normalizer
from tactilecli.jsonio import atomic_path, read_json, write_json
from tactilecli.policy.act.configuration import PolicyConfig
from tactilecli.policy.act.modeling import ContextACT

__all__ = [
    "LoadedPolicy",
    "load_anchors",
    "load_checkpoint",
    "load_policy",
    "save_anchors",
    "save_checkpoint",
]


def _save_tensors_atomic(path: Path, tensors: dict[str, torch.Tensor], meta: dict[str, str] | None = None) -> None:
    with atomic_path(path) as tmp:
        save_file({k: v.detach().contiguous().cpu() for k, v in tensors.items()}, str(tmp), metadata=meta)


def save_anchors(run: Path, anchors: dict[str, np.ndarray]) -> None:
    _save_tensors_atomic(run / "context.safetensors", {k: torch.from_numpy(np.ascontiguousarray(v)) for k, v in anchors.items()})


def load_anchors(run: Path) -> dict[str, np.ndarray] | None:
    """The text anchors a run trained with, or None when it has none (non-text contexts)."""
    path = run / "context.safetensors"
    if not path.is_file():
        return None
    try:
        return {k: v.numpy() for k, v in load_file(str(path)).items()}
    except Exception as exc:
        raise ModelError(f"{path}: unreadable safetensors ({exc})") from exc


def save_weights(path: Path, model: torch.nn.Module) -> None:
    _save_tensors_atomic(path, {f"model.{k}": v for k, v in model.state_dict().items()}, {"format": "tactilecli-policy"})


def save_checkpoint(run: Path, model: torch.nn.Module, optim: torch.optim.Optimizer, *, epoch: int,
                    metrics: list[dict[str, Any]]) -> None:
    """Write checkpoints/last.* for ``epoch`` (the last finished epoch, 0-based)."""
    ck = run / "checkpoints"
    ck.mkdir(parents=True, exist_ok=True)
    tensors = {f"model.{k}": v for k, v in model.state_dict().items()}
    state = optim.state_dict()
    for idx, st in state["state"].items():
        for name, value in st.items():
            tensors[f"optim.{idx}.{name}"] = value if torch.is_tensor(value) else torch.tensor(value)
    meta = {"epoch": epoch, "param_groups": state["param_groups"], "metrics": metrics}
    _save_tensors_atomic(ck / "last.safetensors", tensors, {"format": "tactilecli-policy-checkpoint", "state": json.dumps(meta)})
    write_json(ck / "last.json", meta)


def load_checkpoint(run: Path, model: torch.nn.Module, optim: torch.optim.Optimizer) -> tuple[int, list[dict[str, Any]]]:
    """Restore weights and Adam state; returns (last finished epoch, metrics so far)."""
    ck = run / "checkpoints"
    try:
        with safe_open(str(ck / "last.safetensors"), framework="pt") as f:
            stored = (f.metadata() or {}).get("state")
            tensors = {k: f.get_tensor(k) for k in f.keys()}
        # the state inside the weights file is the one that matches them; last.json is a copy
        meta = json.loads(stored) if stored is not None else json.loads((ck / "last.json").read_text())
    except FileNotFoundError as exc:
        raise ModelError(f"{ck}: no checkpoint to resume ({exc.filename} missing)") from exc
    except Exception as exc:  # JSON, OS and safetensors errors alike
        raise ModelError(f"{ck}: unreadable checkpoint ({exc})") from exc
    _load_model_tensors(model, tensors, source=str(ck / "last.safetensors"))
    state: dict[int, dict[str, torch.Tensor]] = {}
    for key, value in tensors.items():
        if key.startswith("optim."):
            _, idx, name = key.split(".", 2)
            state.setdefault(int(idx), {})[name] = value
    optim.load_state_dict({"state": state, "param_groups": meta["param_groups"]})
    return int(meta["epoch"]), list(meta.get("metrics", []))


def _load_model_tensors(model: torch.nn.Module, tensors: dict[str, torch.Tensor], *, source: str) -> None:
    weights = {k[len("model."):]: v for k, v in tensors.items() if k.startswith("model.")}
    try:
        model.load_state_dict(weights, strict=True)
    except RuntimeError as exc:
        first = str(exc).splitlines()[0]
        raise ModelError(f"{source}: weights do not fit the configured model ({first})") from exc


class LoadedPolicy:
    """A trained run: model (eval mode), configuration, normaliser and provenance."""

    def __init__(self, run: Path, config: PolicyConfig, model: ContextACT, normalizer: Normalizer, doc: dict[str, Any]) -> None:
        self.run = run
        self.config = config
        self.model = model
        self.normalizer = normalizer
        self.doc = doc


def load_policy(run: str | Path) -> LoadedPolicy:
    """Open ``RUN/`` written by train-policy; a missing or mismatched file is a ModelError."""
    root = Path(run)
    cfg_path = root / "config.json"
    if not cfg_path.is_file():
        raise ModelError(f"{cfg_path}: missing: expected a policy run made by train-policy")
    doc = read_json(cfg_path, error=ModelError)
    if not isinstance(doc, dict) or doc.get("kind") != "policy":
        got = doc.get("kind") if isinstance(doc, dict) else type(doc).__name__
        raise ModelError(f"{cfg_path}: kind {got!r}: expected 'policy' (a train-policy run)")
    config = PolicyConfig.from_dict(doc["policy"], source=str(cfg_path))
    normalizer = Normalizer.from_dict(doc.get("normalizer", {}), source=str(cfg_path))
    weights = root / "model.safetensors"
    if not weights.is_file():
        raise ModelError(f"{weights}: missing: the run has not finished training (resume it with --resume)")
    try:
        tensors = load_file(str(weights))
    except Exception as exc:
        raise ModelError(f"{weights}: unreadable safetensors ({exc})") from exc
    model = ContextACT(config.model)
    _load_model_tensors(model, tensors, source=str(weights))
    model.eval()
    return LoadedPolicy(root, config, model, normalizer, doc)
