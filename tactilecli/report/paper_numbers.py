"""The paper's own numbers, as data, so a report can show them beside ours.

Every value here is a **real-robot** result from the paper (Franka Panda with contact-microphone
fin-ray fingers, 136 exploration trials, eight training seeds 0-7), copied from its tables
``rep-ablation``, ``multiseed``, ``paraphrase-vocab`` (appendix text) and ``policy-results-all``.
A report labels them :data:`PAPER_LABEL` wherever it shows them; they are never mixed into our
own means.

Accuracies are ``(mean, sample std over 8 seeds)``; the ``mean`` column's std is taken across the
per-seed axis averages, as in the paper.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    "EXPLORATION_TIME_S",
    "MULTISEED",
    "PAPER_LABEL",
    "POLICY_RESULTS",
    "REP_ABLATION",
    "VOCAB_ACCURACY",
    "PaperAccuracy",
    "PaperPolicyRow",
    "match_context",
    "match_variant",
]

#: How every paper number is labelled in a report.
PAPER_LABEL = "paper (real robot)"

#: Column order of the accuracy tables; ``mean`` is the paper's "Avg.".
COLUMNS: tuple[str, ...] = ("content", "fill", "material", "rigidity", "mean")


@dataclass(frozen=True)
class PaperAccuracy:
    """One row of ``rep-ablation`` / ``multiseed``: per-axis (mean, std) on one split."""

    key: str
    label: str
    group: str
    seen: dict[str, tuple[float, float]]
    unseen: dict[str, tuple[float, float]]


def _acc(label: str, key: str, group: str, seen: list[tuple[float, float]], unseen: list[tuple[float, float]]) -> PaperAccuracy:
    return PaperAccuracy(key, label, group, dict(zip(COLUMNS, seen, strict=True)), dict(zip(COLUMNS, unseen, strict=True)))


#: Table ``rep-ablation`` (modality and token-selection ablations, and the full model).
REP_ABLATION: tuple[PaperAccuracy, ...] = (
    _acc("Vibrotactile only", "vib", "Modality ablation",
         [(0.77, 0.04), (0.82, 0.07), (0.88, 0.06), (0.95, 0.03), (0.86, 0.04)],
         [(0.75, 0.11), (0.71, 0.11), (0.71, 0.12), (0.88, 0.05), (0.76, 0.05)]),
    _acc("Vibrotactile + force", "vib_force", "Modality ablation",
         [(0.81, 0.07), (0.86, 0.05), (0.84, 0.15), (0.98, 0.02), (0.87, 0.06)],
         [(0.80, 0.08), (0.78, 0.06), (0.71, 0.23), (0.92, 0.04), (0.80, 0.08)]),
    _acc("Vibrotactile + velocity", "vib_vel", "Modality ablation",
         [(0.86, 0.06), (0.86, 0.03), (0.87, 0.09), (0.96, 0.03), (0.89, 0.03)],
         [(0.84, 0.05), (0.80, 0.06), (0.78, 0.15), (0.90, 0.05), (0.83, 0.05)]),
    _acc("Mean pooling over all EPs", "mean_all", "Token selection ablation",
         [(0.76, 0.09), (0.76, 0.06), (0.76, 0.05), (0.92, 0.02), (0.80, 0.04)],
         [(0.69, 0.06), (0.69, 0.04), (0.64, 0.05), (0.90, 0.03), (0.73, 0.03)]),
    _acc("Attention over all EPs", "attention_all", "Token selection ablation",
         [(0.77, 0.05), (0.71, 0.03), (0.75, 0.04), (0.93, 0.03), (0.79, 0.02)],
         [(0.72, 0.04), (0.68, 0.06), (0.69, 0.06), (0.95, 0.03), (0.76, 0.03)]),
    _acc("Random 3 tokens per EP", "random_per_ep", "Token selection ablation",
         [(0.73, 0.05), (0.78, 0.05), (0.77, 0.11), (0.93, 0.02), (0.80, 0.03)],
         [(0.73, 0.07), (0.74, 0.05), (0.51, 0.06), (0.91, 0.04), (0.72, 0.03)]),
    _acc("Mean pooling per EP", "mean_per_ep", "Token selection ablation",
         [(0.80, 0.03), (0.85, 0.03), (0.81, 0.06), (0.88, 0.03), (0.84, 0.02)],
         [(0.81, 0.06), (0.79, 0.04), (0.68, 0.06), (0.90, 0.03), (0.80, 0.02)]),
    _acc("Ours (all modalities, top-K)", "ours", "Full model",
         [(0.87, 0.03), (0.94, 0.04), (0.94, 0.04), (0.96, 0.03), (0.93, 0.02)],
         [(0.85, 0.08), (0.81, 0.04), (0.80, 0.14), (0.91, 0.05), (0.84, 0.06)]),
)

#: Table ``multiseed`` (ours against the cross-entropy baseline).
MULTISEED: tuple[PaperAccuracy, ...] = (
    REP_ABLATION[-1],
    _acc("CE baseline", "ce", "Supervised classification",
         [(0.89, 0.05), (0.92, 0.06), (0.90, 0.03), (0.95, 0.04), (0.92, 0.02)],
         [(0.84, 0.06), (0.85, 0.05), (0.82, 0.10), (0.89, 0.04), (0.85, 0.04)]),
)

#: Open-vocabulary decoding (appendix): axis-average accuracy (seen, unseen), mean over 8 seeds.
VOCAB_ACCURACY: dict[str, tuple[float, float]] = {
    "training": (0.93, 0.84),
    "paraphrases": (0.88, 0.81),
    "strict": (0.85, 0.79),
}

#: Exploration time per object (appendix): all six EPs, and without tap_table and slide.
EXPLORATION_TIME_S: dict[str, tuple[float, float]] = {"all EPs": (223.0, 6.0), "without tap_table, slide": (138.0, 4.0)}


@dataclass(frozen=True)
class PaperPolicyRow:
    """One row of ``policy-results-all``: (success, total) counts for strategy and overall."""

    task: str
    objects: str
    context: str
    label: str
    strategy: tuple[int, int]
    overall: tuple[int, int]


def _pol(task: str, objects: str, rows: list[tuple[str, str, tuple[int, int], tuple[int, int]]]) -> list[PaperPolicyRow]:
    return [PaperPolicyRow(task, objects, ctx, label, s, o) for ctx, label, s, o in rows]


#: Table ``policy-results-all``: task -> rows (seen, then unseen). Task keys are the toolkit's task
#: scenes (``tactilecli.scenes.TASKS``): (a) ``rearrange``, (b) ``rearrange-coffee`` (the
#: three-container subset), (c) ``pour``, (d) ``open-box`` (DeltaHand in the paper).
POLICY_RESULTS: dict[str, tuple[PaperPolicyRow, ...]] = {
    "rearrange": tuple(
        _pol("rearrange", "seen", [
            ("none", "Baseline w/o context", (32, 54), (22, 54)),
            ("onehot", "Baseline w/ one-hot context", (49, 54), (42, 54)),
            ("tactile", "Tactile context, vision + tactile", (48, 54), (38, 54)),
            ("text", "Text context, vision + tactile", (51, 54), (45, 54)),
            ("oracle", "Oracle w/ GT text context", (54, 54), (47, 54)),
        ])
        + _pol("rearrange", "unseen", [
            ("none", "Baseline w/o context", (14, 54), (8, 54)),
            ("onehot", "Baseline w/ one-hot context", (43, 54), (26, 54)),
            ("tactile", "Tactile context, vision + tactile", (48, 54), (36, 54)),
            ("text", "Text context, vision + tactile", (50, 54), (36, 54)),
            ("oracle", "Oracle w/ GT text context", (53, 54), (36, 54)),
        ])
    ),
    "rearrange-coffee": tuple(
        _pol("rearrange-coffee", "seen", [
            ("none", "Baseline w/o context", (28, 45), (25, 45)),
            ("nopos", "Baseline w/o obj pos", (34, 45), (32, 45)),
            ("tactile-vision", "Tactile context, vision only", (37, 45), (33, 45)),
            ("tactile", "Tactile context, vision + tactile", (37, 45), (36, 45)),
            ("text-vision", "Text context, vision only", (41, 45), (40, 45)),
            ("text", "Text context, vision + tactile", (45, 45), (45, 45)),
            ("oracle", "Oracle w/ GT text context", (45, 45), (43, 45)),
        ])
    ),
    "pour": tuple(
        _pol("pour", "seen", [
            ("none", "Baseline w/o context", (10, 20), (10, 20)),
            ("text-vision", "Text context, vision only", (19, 20), (16, 20)),
            ("text", "Text context, vision + tactile", (19, 20), (16, 20)),
        ])
        + _pol("pour", "unseen", [
            ("none", "Baseline w/o context", (5, 10), (4, 10)),
            ("text-vision", "Text context, vision only", (9, 10), (8, 10)),
            ("text", "Text context, vision + tactile", (9, 10), (7, 10)),
        ])
    ),
    "open-box": tuple(
        _pol("open-box", "seen", [
            ("none", "Baseline w/o context", (12, 48), (12, 48)),
            ("text", "Text context, vision + tactile", (48, 48), (48, 48)),
        ])
    ),
}

#: Aliases: a normalised variant name (lower case, ``-``/space -> ``_``) -> paper row key.
_VARIANT_ALIASES: dict[str, str] = {
    "vib": "vib", "vibro": "vib", "vibrotactile_only": "vib", "vibro_only": "vib", "vibrotactile": "vib", "audio": "vib", "mel": "vib", "vib_only": "vib",
    "audio_only": "vib", "mel_only": "vib",
    "vib_force": "vib_force", "vibro_force": "vib_force", "vibrotactile___force": "vib_force", "audio_force": "vib_force", "mel_wrench": "vib_force", "vib_wrench": "vib_force",
    "mel_force": "vib_force", "audio_wrench": "vib_force",
    "vib_vel": "vib_vel", "vibro_velocity": "vib_vel", "vibrotactile___velocity": "vib_vel", "vib_velocity": "vib_vel", "audio_velocity": "vib_vel", "mel_velocity": "vib_vel",
    "audio_vel": "vib_vel", "mel_vel": "vib_vel",
    "mean_all": "mean_all", "mean_pool": "mean_all", "meanpool": "mean_all", "mean": "mean_all",
    "mean_pooling": "mean_all", "mean_pool_all": "mean_all",
    "attention_all": "attention_all", "attention": "attention_all", "attn": "attention_all",
    "attention_pool": "attention_all", "attn_all": "attention_all",
    "random_per_ep": "random_per_ep", "random": "random_per_ep", "random3": "random_per_ep",
    "random_3": "random_per_ep", "random3_per_ep": "random_per_ep",
    "mean_per_ep": "mean_per_ep", "per_ep_mean": "mean_per_ep", "ep_mean": "mean_per_ep",
    "mean_pool_per_ep": "mean_per_ep",
    "ours": "ours", "full": "ours", "topk": "ours", "top_k": "ours", "all": "ours", "default": "ours",
    "all_modalities": "ours", "text": "ours", "triplet": "ours",
    "ours_(all_modalities,_top_k)": "ours", "mean_pooling_over_all_eps": "mean_all",
    "attention_over_all_eps": "attention_all", "random_3_tokens_per_ep": "random_per_ep", "mean_pooling_per_ep": "mean_per_ep",
    "ce": "ce", "ce_baseline": "ce", "cross_entropy": "ce", "classifier": "ce",
}


def _norm(name: str) -> str:
    return name.strip().lower().replace("-", "_").replace(" ", "_").replace("+", "_")


def match_variant(name: str) -> PaperAccuracy | None:
    """The paper row that a variant of ours corresponds to, by its name; ``None`` when none does."""
    key = _VARIANT_ALIASES.get(_norm(name))
    if key is None:
        return None
    for row in (*REP_ABLATION, *MULTISEED):
        if row.key == key:
            return row
    return None


_CONTEXT_ALIASES: dict[str, str] = {
    "none": "none", "no_context": "none", "baseline": "none", "without": "none",
    "onehot": "onehot", "one_hot": "onehot", "ce": "onehot",
    "tactile": "tactile", "embedding": "tactile", "rep": "tactile",
    "text": "text", "semantic": "text",
    "oracle": "oracle", "gt": "oracle", "oracle_text": "oracle",
    "nopos": "nopos", "no_pos": "nopos", "no_position": "nopos",
    "tactile_vision": "tactile-vision", "text_vision": "text-vision",
}


def match_context(task: str, objects: str, context: str, vibro: bool | None = None) -> PaperPolicyRow | None:
    """The paper row for one of our policy evaluations (task, seen/unseen, context), if any.

    ``vibro=False`` (no online vibrotactile input) selects the paper's "vision only" rows.
    """
    key = _CONTEXT_ALIASES.get(_norm(context))
    if vibro is False and key == "oracle":
        return None  # the paper's oracle row carries the vibrotactile token; it has none without
    if vibro is False and key in ("text", "tactile"):
        key = f"{key}-vision"
    for row in POLICY_RESULTS.get(task, ()):
        if row.objects == objects and row.context == key:
            return row
    return None
