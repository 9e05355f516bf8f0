"""The paper's numbers as data: internally consistent with the paper's own aggregates."""

from __future__ import annotations

import pytest

from tactilecli.labels import AXES
from tactilecli.report.paper_numbers import (
    MULTISEED,
    POLICY_RESULTS,
    REP_ABLATION,
    VOCAB_ACCURACY,
    match_context,
    match_variant,
)


@pytest.mark.parametrize("row", [*REP_ABLATION, *MULTISEED], ids=lambda r: r.key)
def test_average_column_is_the_mean_of_the_axes(row) -> None:  # type: ignore[no-untyped-def]
    for split in (row.seen, row.unseen):
        # the paper rounds each cell to two decimals: allow one rounding step either way
        assert abs(sum(split[a][0] for a in AXES) / 4 - split["mean"][0]) <= 0.0151


def test_headline_numbers() -> None:
    ours = match_variant("ours")
    assert ours is not None and ours.seen["mean"] == (0.93, 0.02) and ours.unseen["mean"] == (0.84, 0.06)
    ce = match_variant("ce")
    assert ce is not None and (ce.seen["mean"][0], ce.unseen["mean"][0]) == (0.92, 0.85)
    assert VOCAB_ACCURACY["training"] == (ours.seen["mean"][0], ours.unseen["mean"][0])


def test_policy_totals_match_the_papers_aggregate() -> None:
    """Text context (vision + tactile): 154/167 seen, 43/64 unseen; no context: 69/167 and 12/64."""
    def total(context: str, objects: str) -> tuple[int, int]:
        rows = [r for rows in POLICY_RESULTS.values() for r in rows if r.context == context and r.objects == objects]
        return sum(r.overall[0] for r in rows), sum(r.overall[1] for r in rows)

    assert total("text", "seen") == (154, 167)
    assert total("text", "unseen") == (43, 64)
    assert total("none", "seen") == (69, 167)
    assert total("none", "unseen") == (12, 64)


def test_counts_are_possible() -> None:
    for rows in POLICY_RESULTS.values():
        for r in rows:
            assert 0 <= r.strategy[0] <= r.strategy[1] and 0 <= r.overall[0] <= r.overall[1] == r.strategy[1]


def test_matching_names() -> None:
    assert match_variant("vibro_force").key == "vib_force"  # type: ignore[union-attr]
    assert match_variant("Ours (all modalities, top-K)").key == "ours"  # type: ignore[union-attr]
    assert match_variant("something else") is None
    assert match_context("rearrange", "unseen", "one-hot").label == "Baseline w/ one-hot context"  # type: ignore[union-attr]
    assert match_context("pour", "unseen", "oracle") is None
