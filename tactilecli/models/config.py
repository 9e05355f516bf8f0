"""Configuration of the representation model (one dataclass, validated, saved beside a run)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from tactilecli.config import from_dict, to_dict
from tactilecli.errors import ConfigError

__all__ = ["HEADS", "MODALITIES", "NORMS", "SELECTIONS", "SLOT_PROJECTIONS", "VIBRO_ENCODERS", "ModelConfig"]

MODALITIES = ("vibro", "force", "velocity")
#: Token compression: the paper's top-K learner and the four baselines of table ``rep-ablation``.
SELECTIONS = ("topk", "mean_all", "attention_all", "random_per_ep", "mean_per_ep", "mean_max_per_ep")
#: ``triplet``: text-aligned embedding (the paper); ``ce``: four linear heads, cross-entropy.
HEADS = ("triplet", "ce")
NORMS = ("batch", "group", "none")
#: ``cnn``: the PANN Cnn6-like CNN (the paper); ``bands``: an MLP over each mel band's max and
#: mean over the window's frames (a CPU-budget departure, see docs/representation.md)
VIBRO_ENCODERS = ("cnn", "bands")
SLOT_PROJECTIONS = ("flatten", "shared", "per_ep")


@dataclass
class ModelConfig:
    """The token-learner model of section 3.1 / Appendix A.

    Shapes: a trial is T windows; each window gives one token per modality, so the token
    sequence is (len(modalities) * T, d_token).

    Args:
        n_mics: microphones, one input channel each (set from the dataset).
        n_mels: mel bands of a window's log-mel (set from the dataset).
        n_frames: frames of a window's log-mel (set from the dataset).
        modalities: the token kinds, a non-empty subset of ``vibro``, ``force``, ``velocity``.
        vibro_encoder: ``cnn`` (the PANN Cnn6-like CNN, the paper) or ``bands`` (an MLP over each
            mel band's max and mean over the window's frames; a CPU-budget departure, see
            docs/representation.md).
        cnn_widths: channels of the CNN's blocks (5x5 conv, norm, ReLU, 2x2 average pool each).
        cnn_kernel: the CNN's kernel size, odd.
        norm: the CNN's normalisation: ``batch``, ``group`` (GroupNorm(1), per sample) or ``none``.
        d_token: width of a window's token.
        d_hidden: width of the fused token the scorer and the projection see.
        d_obj: width of the object embedding (and of the projected text anchors).
        mlp_hidden: hidden width of the force/velocity MLPs and of the band encoder.
        selection: token compression, one of ``topk`` (the paper's learner), ``mean_all``,
            ``attention_all``, ``random_per_ep``, ``mean_per_ep``, ``mean_max_per_ep``.
        k: tokens the top-K learner keeps.
        random_per_ep: tokens drawn per EP by ``random_per_ep``.
        nograd_unselected: encode the windows the selector drops under no-grad and recompute the
            top-K with grad (needs a per-sample ``norm`` and ``topk``).
        select_noise: training only: Gumbel noise of this scale added to the scores *for
            choosing* the top-K (the soft mask uses the clean scores), so that every modality's
            tokens are sometimes chosen and every encoder learns; 0 disables it (the paper).
        slot_projection: how the K selected tokens become the object feature: ``flatten`` (the
            paper: concatenated in decreasing score order, one linear projection of
            K * d_hidden), ``shared`` (every slot projected by the same linear map and summed:
            the flatten with its K slot weights tied, so a token means the same whatever its
            rank; a departure) or ``per_ep`` (with ``ep_quota``: each EP's K/6 selected tokens
            summed, the 6 EP features flattened in EP order and projected).
        token_norm: LayerNorm each modality's tokens before the fuse projection (it puts the
            modalities on one scale for the scorer, and also removes each token's overall level).
        ep_quota: choose K / 6 tokens from each EP (by score within the EP; slots ordered by EP,
            then by decreasing score) instead of a global top-K (a departure).
        modality_quota: choose K / n_modalities tokens from each modality instead of a global
            top-K (a departure, for small data where one modality's scores crowd out the others).
        head: ``triplet`` (text-aligned embedding, the paper) or ``ce`` (four linear heads,
            cross-entropy).
        text_dim: width of the sentence embeddings of the text anchors (384).
        text_proj_seed: seed of the fixed semi-orthogonal map text_dim -> d_obj applied to the
            text anchors.
        extra: free-form notes saved with the run; the model ignores them.
    """

    # inputs
    n_mics: int = 2
    n_mels: int = 64
    n_frames: int = 69
    modalities: tuple[str, ...] = MODALITIES
    # vibrotactile encoder (PANN Cnn6-like: 5x5 conv, norm, ReLU, 2x2 average pool per block)
    vibro_encoder: str = "cnn"
    cnn_widths: tuple[int, ...] = (64, 128, 256, 512)
    cnn_kernel: int = 5
    norm: str = "batch"
    # token sizes
    d_token: int = 256
    d_hidden: int = 256
    d_obj: int = 256
    mlp_hidden: int = 256
    # token learner
    selection: str = "topk"
    k: int = 18
    random_per_ep: int = 3
    nograd_unselected: bool = False
    select_noise: float = 0.0
    slot_projection: str = "flatten"
    token_norm: bool = True
    ep_quota: bool = False
    modality_quota: bool = False
    # head
    head: str = "triplet"
    text_dim: int = 384
    text_proj_seed: int = 0
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.modalities = tuple(self.modalities)
        self.cnn_widths = tuple(int(w) for w in self.cnn_widths)
        bad = [m for m in self.modalities if m not in MODALITIES]
        if bad or not self.modalities:
            raise ConfigError(f"model.modalities {list(self.modalities)!r}: expected a non-empty subset of {list(MODALITIES)}")
        if len(set(self.modalities)) != len(self.modalities):
            raise ConfigError(f"model.modalities {list(self.modalities)!r}: duplicate entries")
        if self.selection not in SELECTIONS:
            raise ConfigError(f"model.selection {self.selection!r}: expected one of {', '.join(SELECTIONS)}")
        if self.head not in HEADS:
            raise ConfigError(f"model.head {self.head!r}: expected one of {', '.join(HEADS)}")
        if self.vibro_encoder not in VIBRO_ENCODERS:
            raise ConfigError(f"model.vibro_encoder {self.vibro_encoder!r}: expected one of {', '.join(VIBRO_ENCODERS)}")
        if self.norm not in NORMS:
            raise ConfigError(f"model.norm {self.norm!r}: expected one of {', '.join(NORMS)}")
        if self.slot_projection not in SLOT_PROJECTIONS:
            raise ConfigError(f"model.slot_projection {self.slot_projection!r}: expected one of {', '.join(SLOT_PROJECTIONS)}")
        if self.select_noise < 0:
            raise ConfigError(f"model.select_noise {self.select_noise}: expected >= 0")
        if self.modality_quota and self.k % len(self.modalities):
            raise ConfigError(f"model.modality_quota: model.k {self.k} is not divisible by the {len(self.modalities)} modalities")
        if self.slot_projection == "per_ep" and not self.ep_quota:
            raise ConfigError("model.slot_projection 'per_ep' needs model.ep_quota (the slots must be grouped by EP)")
        if self.ep_quota and (self.k % 6 or self.modality_quota):
            raise ConfigError(f"model.ep_quota: model.k {self.k} must be a multiple of the 6 EPs, without model.modality_quota")
        if self.k < 1:
            raise ConfigError(f"model.k {self.k}: expected >= 1")
        if self.random_per_ep < 1:
            raise ConfigError(f"model.random_per_ep {self.random_per_ep}: expected >= 1")
        if not self.cnn_widths or any(w < 1 for w in self.cnn_widths):
            raise ConfigError(f"model.cnn_widths {list(self.cnn_widths)}: expected positive channel counts")
        if self.cnn_kernel % 2 != 1 or self.cnn_kernel < 1:
            raise ConfigError(f"model.cnn_kernel {self.cnn_kernel}: expected an odd size >= 1")
        if min(self.n_mels, self.n_frames) < 2 ** len(self.cnn_widths):
            raise ConfigError(
                f"model.cnn_widths has {len(self.cnn_widths)} pooling blocks, too many for a "
                f"{self.n_mels}x{self.n_frames} spectrogram (model.n_mels / model.n_frames)"
            )
        for name in ("n_mics", "d_token", "d_hidden", "d_obj", "mlp_hidden", "text_dim"):
            if int(getattr(self, name)) < 1:
                raise ConfigError(f"model.{name} {getattr(self, name)}: expected >= 1")
        if self.nograd_unselected and self.norm == "batch":
            raise ConfigError(
                "model.nograd_unselected needs a per-sample norm: model.norm 'batch' would normalise the "
                "no-grad pass and the top-K recomputation with different batch statistics (use model.norm 'group')"
            )
        if self.nograd_unselected and self.selection != "topk":
            raise ConfigError(f"model.nograd_unselected applies to model.selection 'topk' only, got {self.selection!r}")

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON values (tuples as lists), as ``RUN/config.json`` holds them."""
        return to_dict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any], *, source: str | None = None) -> ModelConfig:
        """The inverse of :meth:`to_dict`; a missing field takes its default, an unknown one is a ConfigError."""
        return from_dict(cls, d, source=source, prefix="model.")
