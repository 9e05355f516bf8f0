"""Run files: resolved configuration (JSON), weights and resume state (safetensors), loading.

Nothing here pickles: tensors go to safetensors, everything else to JSON. A file is written to
``<name>.partial-<pid>`` and renamed into place, so a killed process never leaves half a file.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from safetensors.torch import load_file, save_file

from tactilecli import jsonio
from tactilecli.errors import ModelError
from tactilecli.features.normalizer import Normalizer
from tactilecli.jsonio import write_json
from tactilecli.labels import AXES
from tactilecli.models import ModelConfig, TactileRepModel

__all__ = [
    "LoadedRun",
    "RUN_FORMAT",
    "load_run",
    "load_state",
    "save_state",
    "write_tensors",
]

RUN_FORMAT = "tactilecli-rep-run"


def read_json(path: Path) -> Any:
    """:func:`tactilecli.jsonio.read_json` with :class:`ModelError` (a run's checkpoint file)."""
    return jsonio.read_json(path, error=ModelError)


def write_tensors(path: Path, tensors: dict[str, torch.Tensor], metadata: dict[str, str] | None = None) -> None:
    with jsonio.atomic_path(path) as tmp:
        save_file({k: v.detach().contiguous().cpu() for k, v in tensors.items()}, str(tmp), metadata=metadata)


def _read_tensors(path: Path) -> dict[str, torch.Tensor]:
    if not path.is_file():
        raise ModelError(f"{path}: missing")
    try:
        return load_file(str(path))
    except Exception as exc:  # safetensors raises its own error types for damaged headers
        raise ModelError(f"{path}: not a readable safetensors file ({exc})") from exc


def save_state(run: Path, model: torch.nn.Module, optim: torch.optim.Optimizer, sched: Any, epoch: int,
               history: list[dict[str, Any]]) -> None:
    """Resume state after ``epoch`` (1-based count of finished epochs): weights + optimiser moments
    in ``checkpoints/last.safetensors``, epoch/scheduler/history in ``checkpoints/last.json``."""
    tensors = {f"model.{k}": v for k, v in model.state_dict().items()}
    state = optim.state_dict()
    scalars: dict[str, Any] = {}
    for pid, st in state["state"].items():
        for name, value in st.items():
            if torch.is_tensor(value):
                tensors[f"optim.{pid}.{name}"] = value
            else:
                scalars[f"{pid}.{name}"] = value
    write_tensors(run / "checkpoints" / "last.safetensors", tensors, metadata={"epoch": str(epoch)})
    write_json(run / "checkpoints" / "last.json", {
        "epoch": epoch,
        "scheduler": {k: v for k, v in sched.state_dict().items() if isinstance(v, (int, float, list))},
        "optim_param_groups": state["param_groups"],
        "optim_scalars": scalars,
        "history": history,
    })


def load_state(run: Path, model: torch.nn.Module, optim: torch.optim.Optimizer, sched: Any) -> tuple[int, list[dict[str, Any]]]:
    """Restore what :func:`save_state` wrote; returns (finished epochs, history)."""
    meta = read_json(run / "checkpoints" / "last.json")
    tensors = _read_tensors(run / "checkpoints" / "last.safetensors")
    from safetensors import safe_open

    with safe_open(str(run / "checkpoints" / "last.safetensors"), framework="pt") as f:
        stored_epoch = int((f.metadata() or {}).get("epoch", -1))
    if stored_epoch != int(meta["epoch"]):
        raise ModelError(
            f"{run / 'checkpoints'}: last.safetensors is epoch {stored_epoch} but last.json says {meta['epoch']} "
            "(expected the pair of one checkpoint)"
        )
    model_sd = {k[len("model."):]: v for k, v in tensors.items() if k.startswith("model.")}
    try:
        model.load_state_dict(model_sd)
    except RuntimeError as exc:
        raise ModelError(f"{run}: checkpoint does not fit the configured model ({str(exc).splitlines()[0]})") from exc
    per_param: dict[int, dict[str, Any]] = {}
    for k, v in tensors.items():
        if k.startswith("optim."):
            _, pid, name = k.split(".", 2)
            per_param.setdefault(int(pid), {})[name] = v
    for k, v in meta["optim_scalars"].items():
        pid, name = k.split(".", 1)
        per_param.setdefault(int(pid), {})[name] = v
    optim.load_state_dict({"state": per_param, "param_groups": meta["optim_param_groups"]})
    sd = sched.state_dict()
    sd.update(meta["scheduler"])
    sched.load_state_dict(sd)
    return int(meta["epoch"]), list(meta["history"])


@dataclass
class LoadedRun:
    """A finished representation run opened for inference."""

    path: Path
    config: dict[str, Any]
    model: TactileRepModel
    norm: Normalizer
    #: training anchors per axis in the object space: (C_axis, d_obj), class order of AXIS_CLASSES
    anchors: dict[str, torch.Tensor]


def load_run(run: str | os.PathLike[str]) -> LoadedRun:
    """Open RUN/ (config.json, model.safetensors, anchors.safetensors) in eval mode."""
    path = Path(run)
    if not path.is_dir():
        raise ModelError(f"{path}: no such run folder (expected the --out of `tactilecli train-rep`)")
    if not (path / "model.safetensors").is_file():
        hint = " (training did not finish; continue it with `train-rep --resume`)" if (path / "checkpoints").is_dir() else ""
        raise ModelError(f"{path}: no model.safetensors{hint}")
    config = jsonio.read_doc(path / "config.json", RUN_FORMAT, error=ModelError)
    try:
        mcfg = ModelConfig.from_dict(config["model"], source=str(path / "config.json"))
    except KeyError as exc:
        raise ModelError(f"{path / 'config.json'}: no 'model' section") from exc
    model = TactileRepModel(mcfg)
    sd = _read_tensors(path / "model.safetensors")
    try:
        model.load_state_dict(sd)
    except RuntimeError as exc:
        raise ModelError(f"{path / 'model.safetensors'}: does not fit config.json ({str(exc).splitlines()[0]})") from exc
    model.eval()
    text = _read_tensors(path / "anchors.safetensors")
    anchors = {}
    for axis in AXES:
        key = f"text.{axis}"
        if key not in text:
            raise ModelError(f"{path / 'anchors.safetensors'}: no tensor {key!r}")
        anchors[axis] = model.anchor_space(text[key])
    norm = Normalizer.from_stats(config["data"]["stats"], where=str(path / "config.json"))
    return LoadedRun(path, config, model, norm, anchors)
