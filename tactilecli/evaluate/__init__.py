"""Metrics, decoding (vocabularies, streaming, EP subsets), embeddings, experiment suites."""

from tactilecli.evaluate.experiment import SUITES, parse_seeds, run_experiment, summarise, table_markdown
from tactilecli.evaluate.inference import decode, embed, evaluate

__all__ = ["SUITES", "decode", "embed", "evaluate", "parse_seeds", "run_experiment", "summarise", "table_markdown"]
