"""Property vocabularies: the paper's training prompts, its 29 inference paraphrases, the
17-phrase strict subset, and user vocabulary files (YAML).

A :class:`Vocabulary` maps ``axis -> class -> [prompt, ...]`` for the four property axes of
:mod:`tactilecli.labels`. Decoding scores every prompt of an axis and the class of the best
prompt wins; several prompts of one class are alternatives, not an average.

Source: the paper's Appendix table ``paraphrase-vocab``. The ``empty`` class of the content and
fill axes shares one training prompt ("empty"); its six paraphrases are split between the two
axes (the paper does not list the split): the three that speak of contents (``nothing inside``,
``contains nothing``, ``no contents``) go to ``content``, the three that speak of a container's
state (``hollow``, ``vacant``, ``unfilled``) to ``fill``.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import yaml

from tactilecli.errors import ConfigError
from tactilecli.labels import AXES, AXIS_CLASSES

__all__ = [
    "BUILTIN_VOCABS",
    "PARAPHRASES",
    "STRICT",
    "TRAINING_PROMPTS",
    "Vocabulary",
    "load_vocab",
    "resolve_vocab",
]

#: Training prompts per axis and class (Appendix table ``paraphrase-vocab``).
TRAINING_PROMPTS: dict[str, dict[str, list[str]]] = {
    "content": {
        "empty": ["empty"],
        "solid": ["solid content"],
        "granular": ["granular", "particle"],
        "liquid": ["liquid", "fluid"],
    },
    "fill": {
        "empty": ["empty"],
        "half": ["half"],
        "full": ["full", "fully filled"],
    },
    "material": {"plastic": ["plastic"], "metal": ["metal"], "glass": ["glass"]},
    "rigidity": {"rigid": ["rigid"], "deformable": ["deformable"]},
}

#: The 29 inference paraphrases (the ``empty`` six split between content and fill, see above).
PARAPHRASES: dict[str, dict[str, list[str]]] = {
    "content": {
        "empty": ["nothing inside", "contains nothing", "no contents"],
        "solid": ["a solid object inside", "one solid piece inside"],
        "granular": ["grains inside", "powder", "pellets"],
        "liquid": ["water inside", "sloshing liquid"],
    },
    "fill": {
        "empty": ["hollow", "vacant", "unfilled"],
        "half": ["at half capacity", "midway level"],
        "full": ["filled to the top", "completely filled"],
    },
    "material": {
        "plastic": ["made of plastic", "polymer"],
        "metal": ["metallic", "made of metal", "steel"],
        "glass": ["made of glass", "glassy"],
    },
    "rigidity": {
        "rigid": ["stiff", "unbending", "firm"],
        "deformable": ["squishy", "pliable"],
    },
}

#: The 17 paraphrases that share no word stem with any training prompt (italics in the paper).
STRICT: dict[str, dict[str, list[str]]] = {
    "content": {
        "empty": ["nothing inside", "contains nothing", "no contents"],
        "granular": ["grains inside", "powder", "pellets"],
        "liquid": ["water inside"],
    },
    "fill": {"empty": ["hollow", "vacant"], "half": ["midway level"]},
    "material": {"plastic": ["polymer"], "metal": ["steel"]},
    "rigidity": {"rigid": ["stiff", "unbending", "firm"], "deformable": ["squishy", "pliable"]},
}


@dataclass(frozen=True)
class Vocabulary:
    """Candidate prompts per axis and class. ``prompts[axis][cls]`` is a non-empty list."""

    name: str
    prompts: Mapping[str, Mapping[str, tuple[str, ...]]]

    def axis_prompts(self, axis: str) -> list[tuple[str, str]]:
        """``[(class, prompt), ...]`` for one axis, in class order of :data:`AXIS_CLASSES`."""
        out: list[tuple[str, str]] = []
        for cls in AXIS_CLASSES[axis]:
            out.extend((cls, p) for p in self.prompts.get(axis, {}).get(cls, ()))
        return out

    def all_prompts(self) -> list[str]:
        """Every distinct prompt, sorted (the order of the anchor cache)."""
        return sorted({p for axis in self.prompts.values() for ps in axis.values() for p in ps})

    def n_prompts(self) -> int:
        """Number of (axis, class, prompt) entries; a prompt shared by two axes counts twice."""
        return sum(len(ps) for axis in self.prompts.values() for ps in axis.values())

    def digest(self) -> str:
        """A short hash of the vocabulary's content (for caches and run configs)."""
        blob = json.dumps(self.to_dict(), sort_keys=True).encode()
        return hashlib.sha256(blob).hexdigest()[:16]

    def to_dict(self) -> dict[str, dict[str, list[str]]]:
        return {a: {c: list(ps) for c, ps in classes.items()} for a, classes in self.prompts.items()}


def _freeze(name: str, table: Mapping[str, Mapping[str, list[str]]]) -> Vocabulary:
    return Vocabulary(name, {a: {c: tuple(ps) for c, ps in cl.items()} for a, cl in table.items()})


BUILTIN_VOCABS: dict[str, Vocabulary] = {
    "training": _freeze("training", TRAINING_PROMPTS),
    "paraphrases": _freeze("paraphrases", PARAPHRASES),
    "strict": _freeze("strict", STRICT),
}


def _check_table(where: str, table: object) -> dict[str, dict[str, list[str]]]:
    """Validate ``{axis: {class: [prompt...] | prompt}}``; raise ConfigError naming ``where``."""
    if not isinstance(table, dict):
        raise ConfigError(f"{where}: expected a mapping axis -> class -> prompts, got {type(table).__name__}")
    out: dict[str, dict[str, list[str]]] = {}
    for axis, classes in table.items():
        if axis not in AXES:
            raise ConfigError(f"{where}: unknown axis {axis!r} (expected one of {', '.join(AXES)})")
        if not isinstance(classes, dict):
            raise ConfigError(f"{where}: axis {axis!r}: expected a mapping class -> prompts")
        out[axis] = {}
        for cls, prompts in classes.items():
            if cls not in AXIS_CLASSES[axis]:
                raise ConfigError(
                    f"{where}: {axis}: unknown class {cls!r} (expected one of {', '.join(AXIS_CLASSES[axis])})"
                )
            if isinstance(prompts, str):
                prompts = [prompts]
            if not isinstance(prompts, list) or not prompts or not all(
                isinstance(p, str) and p.strip() for p in prompts
            ):
                raise ConfigError(f"{where}: {axis}.{cls}: expected a non-empty list of non-empty strings, got {prompts!r}")
            out[axis][cls] = [p.strip() for p in prompts]
    return out


def load_vocab(path: str | Path) -> Vocabulary:
    """Read a user vocabulary file.

    Format (YAML)::

        base: paraphrases        # optional: training | paraphrases | strict | none (default training)
        mode: add                # add (default): append to the base's prompts; replace: per class
        prompts:
          material:
            metal: [steel, aluminium can]
            glass: jar

    With ``mode: replace`` a class listed in ``prompts`` keeps only the given prompts; classes not
    listed keep the base's. Every class of every axis must end with at least one prompt.
    """
    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    except FileNotFoundError as exc:
        raise ConfigError(f"{path}: vocabulary file not found") from exc
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: cannot read vocabulary file ({exc})") from exc
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML ({str(exc).splitlines()[0]})") from exc
    if not isinstance(doc, dict) or "prompts" not in doc:
        raise ConfigError(f"{path}: expected a mapping with a 'prompts' key (axis -> class -> prompts)")
    unknown = set(doc) - {"base", "mode", "prompts"}
    if unknown:
        raise ConfigError(f"{path}: unknown key(s) {sorted(unknown)} (expected base, mode, prompts)")
    base_name = str(doc.get("base", "training"))
    if base_name not in (*BUILTIN_VOCABS, "none"):
        raise ConfigError(f"{path}: base {base_name!r} (expected training, paraphrases, strict or none)")
    mode = str(doc.get("mode", "add"))
    if mode not in ("add", "replace"):
        raise ConfigError(f"{path}: mode {mode!r} (expected add or replace)")
    table = _check_table(str(path), doc["prompts"])
    merged: dict[str, dict[str, list[str]]] = {a: {} for a in AXES}
    if base_name != "none":
        for a, cl in BUILTIN_VOCABS[base_name].to_dict().items():
            merged[a] = {c: list(ps) for c, ps in cl.items()}
    for a, cl in table.items():
        for c, ps in cl.items():
            if mode == "replace":
                merged[a][c] = list(ps)
            else:
                merged[a][c] = list(dict.fromkeys([*merged[a].get(c, []), *ps]))
    for a in AXES:
        missing = [c for c in AXIS_CLASSES[a] if not merged[a].get(c)]
        if missing:
            raise ConfigError(f"{path}: axis {a!r} has no prompt for class(es) {missing} (base {base_name!r})")
    return _freeze(path.stem, merged)


def resolve_vocab(spec: str | os.PathLike[str]) -> Vocabulary:
    """``training``/``paraphrases``/``strict`` or a path to a YAML vocabulary file."""
    if isinstance(spec, str) and spec in BUILTIN_VOCABS:
        return BUILTIN_VOCABS[spec]
    path = Path(spec)
    if not path.exists():
        raise ConfigError(
            f"--vocab {str(spec)!r}: neither a built-in vocabulary (training, paraphrases, strict) nor an existing file"
        )
    return load_vocab(path)
