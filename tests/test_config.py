"""The shared configuration API (tactilecli.config) and the configuration classes of both halves."""

from __future__ import annotations

import json

import pytest

from tactilecli.config import coerce, flatten_overrides, from_dict, parse_sets, to_dict, undocumented_fields
from tactilecli.errors import ConfigError
from tactilecli.models.config import ModelConfig
from tactilecli.policy.act.configuration import ACTConfig, ContextKind, PolicyConfig, PolicyTrainConfig, preset_config
from tactilecli.train.config import RepConfig, TrainConfig, resolve_config

CLASSES = (ModelConfig, TrainConfig, RepConfig, ACTConfig, PolicyTrainConfig, PolicyConfig)


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.__name__)
def test_every_field_is_documented(cls: type) -> None:
    assert undocumented_fields(cls) == []


def test_parse_sets_and_flatten() -> None:
    assert parse_sets(["model.k=9", "training.lr=1e-3", "model.norm=group", "model.cnn_widths=[4, 8]"]) == {
        "model.k": 9, "training.lr": 1e-3, "model.norm": "group", "model.cnn_widths": [4, 8]}
    for bad in ("model.k", "=3", ""):
        with pytest.raises(ConfigError, match="expected section.field=value"):
            parse_sets([bad])
    assert flatten_overrides({"model": {"k": 9}, "training.lr": 1, "epochs": 2}) == {"model.k": 9, "training.lr": 1, "epochs": 2}


@pytest.mark.parametrize(
    ("value", "tp", "want"),
    [("3", int, 3), (3.0, int, 3), ("1e-3", float, 1e-3), (2, float, 2.0), ("true", bool, True), ("off", bool, False),
     (1, bool, True), ("16,32", tuple[int, ...], (16, 32)), ([16, 32], tuple[int, ...], (16, 32)),
     ("[64, 64]", tuple[int, int], (64, 64)), ("null", float | None, None), ("0.5", float | None, 0.5),
     ("oracle", ContextKind, ContextKind.oracle), ('{"a": 1}', dict, {"a": 1})],
)
def test_coerce_reads_text_and_values(value: object, tp: object, want: object) -> None:
    assert coerce("s.f", value, tp) == want


@pytest.mark.parametrize(
    ("value", "tp", "says"),
    [("many", int, "s.f='many': expected an integer"), (2.5, int, "s.f=2.5: expected an integer"),
     (True, int, "expected an integer"), ("x", float, "expected a number"), ("maybe", bool, "expected true or false"),
     (3, str, "s.f=3: expected a string"), ("[1, 2, 3]", tuple[int, int], "expected a list of 2 integers"),
     ("label", ContextKind, "expected one of none, no-position"), ("x", float | None, "expected a number or null")],
)
def test_coerce_errors_name_key_value_and_type(value: object, tp: object, says: str) -> None:
    with pytest.raises(ConfigError) as err:
        coerce("s.f", value, tp)
    assert says in str(err.value) and "\n" not in str(err.value)


def test_one_override_syntax_for_both_halves() -> None:
    rep = resolve_config("tiny", {"model.k": "6", "training.epochs": "3", "lr": 0.01})
    assert (rep.model.k, rep.training.epochs, rep.training.lr) == (6, 3, 0.01)
    pol = preset_config("tiny", context="none", overrides={"model.dim": "64", "train.max_steps_per_epoch": "null"})
    assert pol.model.dim == 64 and pol.train.max_steps_per_epoch is None
    assert preset_config("tiny", context="none", overrides={"model": {"dim": 64}}).model.dim == 64
    for call, says in (
        (lambda: resolve_config("tiny", {"model.kk": 3}), "override 'model.kk': unknown model field"),
        (lambda: resolve_config("tiny", {"optim.lr": 3}), "override 'optim.lr': unknown section 'optim'"),
        (lambda: preset_config("tiny", context="none", overrides={"dim": 3}), "override 'dim': expected section.field"),
        (lambda: preset_config("tiny", context="none", overrides={"train.lr": "fast"}), "train.lr='fast': expected a number"),
        (lambda: resolve_config("tiny", {"training.lr": 0}), "training.lr 0.0: expected > 0"),
        (lambda: preset_config("tiny", context="none", overrides={"train.val_fraction": 1}),
         "train.val_fraction=1.0: expected 0 < value < 1"),
        (lambda: preset_config("tiny", context="none", overrides={"model.dropout": 1}), "model.dropout=1.0: expected"),
    ):
        with pytest.raises(ConfigError, match=says):
            call()


def test_dict_round_trips() -> None:
    rep = resolve_config("cpu", {"model.modalities": "vibro,force"})
    doc = json.loads(json.dumps(to_dict(rep)))
    assert doc["model"]["modalities"] == ["vibro", "force"] and RepConfig.from_dict(doc) == rep
    pol = preset_config("cpu", context="text", seed=4, data={"context_dim": 384, "image_size": (64, 64)})
    doc = json.loads(json.dumps(pol.to_dict()))
    assert doc["context"] == "text" and doc["model"]["image_size"] == [64, 64]
    assert PolicyConfig.from_dict(doc) == pol
    with pytest.raises(ConfigError, match="run/config.json: unknown key.*model.width"):
        PolicyConfig.from_dict({**doc, "model": {**doc["model"], "width": 3}}, source="run/config.json")
    with pytest.raises(ConfigError, match="run/config.json: context='label'"):
        PolicyConfig.from_dict({**doc, "context": "label"}, source="run/config.json")
    assert from_dict(TrainConfig, {}) == TrainConfig()
