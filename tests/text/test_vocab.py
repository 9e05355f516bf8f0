"""Vocabularies: the paper's tables, the strict subset's no-shared-stem rule, user YAML files."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from tactilecli.errors import ConfigError
from tactilecli.labels import AXES, AXIS_CLASSES
from tactilecli.text import BUILTIN_VOCABS, PARAPHRASES, STRICT, TRAINING_PROMPTS, load_vocab, resolve_vocab

FIXTURES = Path(__file__).resolve().parents[2] / "fixtures" / "vocab"


def _stems(text: str) -> set[str]:
    """A small suffix-stripping stemmer: enough for these short prompts."""
    out = set()
    for w in re.findall(r"[a-z]+", text.lower()):
        if len(w) <= 2 or w in {"the", "to", "of", "inside", "made", "one", "at"}:
            continue
        w = w[2:] if w.startswith("un") and len(w) > 5 else w
        for suf in ("ing", "ed", "ly", "ic", "y", "s"):
            if w.endswith(suf) and len(w) - len(suf) >= 4:
                w = w[: -len(suf)]
                break
        out.add(w)
    return out


def _share(a: set[str], b: set[str]) -> set[str]:
    return {x for x in a for y in b if x.startswith(y) or y.startswith(x)}


#: The paper marks "no contents" strict although "solid content" is a training prompt; kept as
#: the paper's table has it.
PAPER_EXCEPTIONS = {"no contents"}


def test_paper_counts() -> None:
    assert BUILTIN_VOCABS["paraphrases"].n_prompts() == 29
    assert BUILTIN_VOCABS["strict"].n_prompts() == 17
    # 15 training prompt entries, "empty" shared by content and fill
    assert BUILTIN_VOCABS["training"].n_prompts() == 15
    assert TRAINING_PROMPTS["content"]["empty"] == TRAINING_PROMPTS["fill"]["empty"] == ["empty"]


def test_every_class_has_training_prompts_and_paraphrases() -> None:
    for axis in AXES:
        for cls in AXIS_CLASSES[axis]:
            assert TRAINING_PROMPTS[axis][cls]
            assert PARAPHRASES[axis][cls]


def test_strict_is_a_subset_sharing_no_stem_with_training() -> None:
    train_stems = set().union(*(_stems(p) for a in TRAINING_PROMPTS.values() for ps in a.values() for p in ps))
    for axis, classes in STRICT.items():
        for cls, prompts in classes.items():
            for p in prompts:
                assert p in PARAPHRASES[axis][cls]
                if p not in PAPER_EXCEPTIONS:
                    assert not _share(_stems(p), train_stems), (p, _share(_stems(p), train_stems))
    # and the paraphrases outside the strict subset do share a stem
    for axis, classes in PARAPHRASES.items():
        for cls, prompts in classes.items():
            for p in prompts:
                if p not in STRICT.get(axis, {}).get(cls, []):
                    assert _share(_stems(p), train_stems), p


def test_empty_paraphrases_split_between_content_and_fill() -> None:
    both = PARAPHRASES["content"]["empty"] + PARAPHRASES["fill"]["empty"]
    assert sorted(both) == sorted(["hollow", "nothing inside", "contains nothing", "no contents", "vacant", "unfilled"])


def test_axis_prompts_order_and_digest() -> None:
    v = BUILTIN_VOCABS["training"]
    assert v.axis_prompts("content")[0] == ("empty", "empty")
    assert [c for c, _ in v.axis_prompts("rigidity")] == ["rigid", "deformable"]
    assert v.digest() != BUILTIN_VOCABS["paraphrases"].digest()


def test_yaml_add_and_replace(tmp_path: Path) -> None:
    f = tmp_path / "mine.yaml"
    f.write_text("base: training\nmode: add\nprompts:\n  material:\n    metal: [steel, aluminium can]\n    glass: jar\n")
    v = load_vocab(f)
    assert v.name == "mine"
    assert v.prompts["material"]["metal"] == ("metal", "steel", "aluminium can")
    assert v.prompts["material"]["glass"] == ("glass", "jar")
    f.write_text("base: paraphrases\nmode: replace\nprompts:\n  rigidity:\n    rigid: [hard]\n")
    v = load_vocab(f)
    assert v.prompts["rigidity"]["rigid"] == ("hard",)
    assert v.prompts["rigidity"]["deformable"] == ("squishy", "pliable")


def test_committed_fixture_vocab_loads() -> None:
    v = load_vocab(FIXTURES / "household.yaml")
    assert "steel can" in v.prompts["material"]["metal"]
    assert resolve_vocab(FIXTURES / "household.yaml").digest() == v.digest()


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("prompts:\n  colour:\n    red: [red]\n", "unknown axis 'colour'"),
        ("prompts:\n  material:\n    wood: [wood]\n", "unknown class 'wood'"),
        ("prompts:\n  material:\n    metal: []\n", "non-empty list"),
        ("prompts:\n  material:\n    metal: [3]\n", "non-empty list"),
        ("base: nope\nprompts: {}\n", "base 'nope'"),
        ("mode: merge\nprompts: {}\n", "mode 'merge'"),
        ("vocab: {}\n", "'prompts' key"),
        ("prompts: {}\nextra: 1\n", "unknown key"),
        ("prompts: [a, b]\n", "expected a mapping"),
        ("base: none\nprompts:\n  material:\n    metal: [steel]\n", "no prompt for class"),
        ("prompts: {material: [\n", "not valid YAML"),
    ],
)
def test_yaml_errors(tmp_path: Path, text: str, match: str) -> None:
    f = tmp_path / "bad.yaml"
    f.write_text(text)
    with pytest.raises(ConfigError, match=re.escape(match)):
        load_vocab(f)


def test_yaml_is_read_with_safe_load(tmp_path: Path) -> None:
    f = tmp_path / "evil.yaml"
    f.write_text("prompts: !!python/object/apply:os.system ['echo pwned']\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_vocab(f)


def test_resolve_errors(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="neither a built-in vocabulary"):
        resolve_vocab("paraphrase")
    with pytest.raises(ConfigError, match="vocabulary file not found"):
        load_vocab(tmp_path / "missing.yaml")
