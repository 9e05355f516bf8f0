"""Property vocabularies and text-anchor embeddings (sentence-transformers, offline)."""

from tactilecli.text.anchors import TEXT_DIM, cache_dir, embed_texts, model_dir, model_id
from tactilecli.text.vocab import (
    BUILTIN_VOCABS,
    PARAPHRASES,
    STRICT,
    TRAINING_PROMPTS,
    Vocabulary,
    load_vocab,
    resolve_vocab,
)

__all__ = [
    "BUILTIN_VOCABS",
    "PARAPHRASES",
    "STRICT",
    "TEXT_DIM",
    "TRAINING_PROMPTS",
    "Vocabulary",
    "cache_dir",
    "embed_texts",
    "load_vocab",
    "model_dir",
    "model_id",
    "resolve_vocab",
]
