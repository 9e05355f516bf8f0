"""The token-learner representation model (paper section 3.1, Appendix A).

``TactileRepModel(config)``: per-window encoders -> one multimodal token sequence -> linear
projection to ``d_hidden`` -> compression (top-K token learner or a baseline) -> linear projection
to the ``d_obj`` object embedding, l2-normalised. With ``head='ce'`` four linear heads on the
(unnormalised) object feature give per-axis logits instead.

A batch (see :mod:`tactilecli.train.data`) holds B trials with flat windows:
``mel`` (N, n_mics, 64, 69), ``wrench`` (N, 50, 6), ``velocity`` (N, 50, 3) (all normalised),
``win_trial`` (N,) and ``win_pos`` (N,) placing each window in a (B, T) grid, ``ep`` (B, T) long
(-1 for padding and transit), ``window_valid`` (B, T) bool. Token sequence layout per trial:
modality-major, ``[m0 w0..w(T-1), m1 w0.., ...]`` so L = n_modalities * T.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from tactilecli.labels import AXES, AXIS_CLASSES
from tactilecli.models import selection as sel
from tactilecli.models.config import ModelConfig
from tactilecli.models.encoders import BandEncoder, Cnn6Encoder, SeriesEncoder

__all__ = ["Output", "TactileRepModel", "text_projection"]

_INPUTS = {"vibro": "mel", "force": "wrench", "velocity": "velocity"}


def text_projection(d_obj: int, text_dim: int, seed: int) -> torch.Tensor:
    """A fixed semi-orthogonal map (d_obj, text_dim) with orthonormal rows, from a seeded Gaussian.

    It carries the 384-d text space into the 256-d object space while approximately keeping the
    cosine geometry between prompts (so paraphrases near a training prompt stay near it).
    """
    g = torch.Generator().manual_seed(seed)
    a = torch.randn(text_dim, d_obj, generator=g, dtype=torch.float64)
    q, _ = torch.linalg.qr(a)  # (text_dim, d_obj), orthonormal columns
    return q.T.contiguous().to(torch.float32)


@dataclass
class Output:
    """Model output for B trials. ``embedding`` (B, d_obj) l2-normalised; ``logits`` per axis for
    the CE head; ``idx`` (B, K) selected token positions (top-K only), ``scores`` (B, L)."""

    embedding: torch.Tensor
    logits: dict[str, torch.Tensor] | None
    idx: torch.Tensor | None
    ok: torch.Tensor | None
    scores: torch.Tensor | None


class TactileRepModel(nn.Module):
    text_proj: torch.Tensor  # a buffer (register_buffer in __init__)

    def __init__(self, config: ModelConfig) -> None:
        super().__init__()
        self.config = c = config
        enc: dict[str, nn.Module] = {}
        if "vibro" in c.modalities and c.vibro_encoder == "bands":
            enc["vibro"] = BandEncoder(n_mics=c.n_mics, n_mels=c.n_mels, hidden=c.mlp_hidden, d_token=c.d_token)
        elif "vibro" in c.modalities:
            enc["vibro"] = Cnn6Encoder(
                n_mics=c.n_mics, widths=c.cnn_widths, kernel=c.cnn_kernel, norm=c.norm, d_token=c.d_token
            )
        if "force" in c.modalities:
            enc["force"] = SeriesEncoder(d_in=6, hidden=c.mlp_hidden, d_token=c.d_token)
        if "velocity" in c.modalities:
            enc["velocity"] = SeriesEncoder(d_in=3, hidden=c.mlp_hidden, d_token=c.d_token)
        self.encoders = nn.ModuleDict(enc)
        # One LayerNorm per modality: the three encoders' tokens come out at very different scales
        # (max+mean of ReLU features), and the scorer would otherwise rank whole modalities by scale.
        self.token_norms = nn.ModuleDict({m: nn.LayerNorm(c.d_token) if c.token_norm else nn.Identity() for m in enc})
        self.fuse = nn.Linear(c.d_token, c.d_hidden)
        if c.selection == "topk":
            self.topk: sel.TopK | None = sel.TopK(c.d_hidden, c.k)
            n_feat = {"flatten": c.k * c.d_hidden, "shared": c.d_hidden, "per_ep": sel.N_EPS * c.d_hidden}[c.slot_projection]
        else:
            self.topk = None
            if c.selection == "random_per_ep":
                n_feat = sel.N_EPS * c.random_per_ep * c.d_hidden
            elif c.selection == "mean_max_per_ep":
                n_feat = 2 * sel.N_EPS * c.d_hidden
            elif c.selection == "mean_per_ep":
                n_feat = sel.N_EPS * c.d_hidden
            else:
                n_feat = c.d_hidden
        self.attn = nn.Linear(c.d_hidden, 1) if c.selection == "attention_all" else None
        self.project = nn.Linear(n_feat, c.d_obj)
        self.heads = (
            nn.ModuleDict({a: nn.Linear(c.d_obj, len(AXIS_CLASSES[a])) for a in AXES}) if c.head == "ce" else None
        )
        self.register_buffer("text_proj", text_projection(c.d_obj, c.text_dim, c.text_proj_seed), persistent=False)
        #: multiplier of ``select_noise`` set by the training loop (its annealing schedule); 1 by default
        self.noise_scale = 1.0
        #: feed the vibrotactile encoder channels_last tensors (``training.channels_last``, set by the
        #: training loop); False by default
        self.channels_last = False

    # ---- tokens -------------------------------------------------------------------------
    def encode_windows(self, batch: dict[str, torch.Tensor], modality: str, rows: torch.Tensor | None = None) -> torch.Tensor:
        """Tokens (n, d_token) of one modality for the windows ``rows`` (all when None)."""
        x = batch[_INPUTS[modality]]
        if rows is not None:
            x = x[rows]
        if modality == "vibro" and self.channels_last:
            x = x.contiguous(memory_format=torch.channels_last)
        return self.token_norms[modality](self.encoders[modality](x))

    def token_grid(self, batch: dict[str, torch.Tensor], chunk: int = 0) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Encode every window: (tokens (B, L, d_token), valid (B, L), ep (B, L)).

        ``chunk`` > 0 encodes the windows in chunks of that many (bounded memory under no-grad).
        """
        b, t = batch["window_valid"].shape
        n = batch["win_trial"].shape[0]
        grids = []
        for m in self.config.modalities:
            if chunk and n > chunk:
                tok = torch.cat(
                    [self.encode_windows(batch, m, torch.arange(i, min(i + chunk, n))) for i in range(0, n, chunk)]
                )
            else:
                tok = self.encode_windows(batch, m)
            grid = tok.new_zeros(b, t, tok.shape[-1])
            grid[batch["win_trial"], batch["win_pos"]] = tok
            grids.append(grid)
        n_mod = len(self.config.modalities)
        tokens = torch.cat(grids, dim=1)
        valid = batch["window_valid"].repeat(1, n_mod)
        ep = batch["ep"].repeat(1, n_mod)
        return tokens, valid, ep

    def token_windows(self, idx: torch.Tensor, t: int) -> tuple[torch.Tensor, torch.Tensor]:
        """Map sequence positions (B, K) to (modality index, window position)."""
        return idx // t, idx % t

    # ---- compression and heads ----------------------------------------------------------
    def _pool(
        self, h: torch.Tensor, valid: torch.Tensor, ep: torch.Tensor, generator: torch.Generator | None
    ) -> tuple[torch.Tensor, torch.Tensor | None, torch.Tensor | None, torch.Tensor | None]:
        c = self.config
        if c.selection == "topk":
            assert self.topk is not None
            s = self.topk.scores(h)
            idx, ok = self._select(self._choice_scores(s, generator), valid, ep)
            return self.topk.select(h, s, valid, idx, ok), idx, ok, s
        if c.selection == "mean_all":
            return sel.mean_pool(h, valid), None, None, None
        if c.selection == "attention_all":
            assert self.attn is not None
            logits = self.attn(h).squeeze(-1)
            return sel.attention_pool(h, logits, valid), None, None, logits
        if c.selection == "mean_per_ep":
            return sel.mean_per_ep(h, valid, ep), None, None, None
        if c.selection == "mean_max_per_ep":
            return torch.cat([sel.mean_per_ep(h, valid, ep), sel.max_per_ep(h, valid, ep)], dim=1), None, None, None
        return sel.random_per_ep(h, valid, ep, c.random_per_ep, generator), None, None, None

    def _select(self, choice: torch.Tensor, valid: torch.Tensor, ep: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Top-K positions (B, K) in decreasing ``choice`` score; per-modality or per-EP quota if configured."""
        assert self.topk is not None
        k = self.topk.k
        if self.config.ep_quota:  # K/6 per EP, slots in EP order, by decreasing score within an EP
            parts = [sel.topk_indices(choice, valid & (ep == e), k // sel.N_EPS) for e in range(sel.N_EPS)]
            return torch.cat([p[0] for p in parts], dim=1), torch.cat([p[1] for p in parts], dim=1)
        n_mod = len(self.config.modalities)
        if not self.config.modality_quota or n_mod == 1:
            return sel.topk_indices(choice, valid, k)
        t = choice.shape[1] // n_mod
        parts = [sel.topk_indices(choice[:, m * t:(m + 1) * t], valid[:, m * t:(m + 1) * t], k // n_mod) for m in range(n_mod)]
        idx = torch.cat([p[0] + m * t for m, p in enumerate(parts)], dim=1)
        ok = torch.cat([p[1] for p in parts], dim=1)
        key = choice.detach().gather(1, idx).masked_fill(~ok, float("-inf"))
        order = key.argsort(dim=1, descending=True, stable=True)
        return idx.gather(1, order), ok.gather(1, order)

    def _choice_scores(self, scores: torch.Tensor, generator: torch.Generator | None) -> torch.Tensor:
        """Scores used to *choose* the top-K: Gumbel-perturbed in training when select_noise > 0."""
        tau = self.config.select_noise * self.noise_scale
        if not (self.training and tau > 0):
            return scores
        u = torch.rand(scores.shape, generator=generator).clamp_(1e-9, 1 - 1e-9)
        return scores.detach() - tau * torch.log(-torch.log(u))

    def _finish(self, feat: torch.Tensor) -> tuple[torch.Tensor, dict[str, torch.Tensor] | None]:
        if self.topk is not None and self.config.slot_projection == "shared":
            # (B, K*D) -> (B, K, D) summed over slots: the same map for every rank
            feat = feat.view(feat.shape[0], self.topk.k, -1).sum(1)
        elif self.topk is not None and self.config.slot_projection == "per_ep":
            # slots come grouped by EP (ep_quota): (B, 6, K/6, D) summed within each EP
            feat = feat.view(feat.shape[0], sel.N_EPS, self.topk.k // sel.N_EPS, -1).sum(2).flatten(1)
        obj = self.project(feat)
        logits = {a: head(obj) for a, head in self.heads.items()} if self.heads is not None else None
        return F.normalize(obj, dim=-1), logits

    def forward(
        self,
        batch: dict[str, torch.Tensor],
        *,
        token_mask: torch.Tensor | None = None,
        generator: torch.Generator | None = None,
        chunk: int = 0,
    ) -> Output:
        """Embed B trials. ``token_mask`` (B, L) further restricts the candidate tokens (streaming,
        EP subsets). In training with ``nograd_unselected`` every window is encoded under no-grad,
        the scoring MLP sees the detached tokens, and the K selected tokens are re-encoded with grad.
        """
        c = self.config
        if self.training and c.nograd_unselected and c.selection == "topk" and torch.is_grad_enabled():
            return self._forward_nograd(batch, token_mask=token_mask, chunk=chunk, generator=generator)
        tokens, valid, ep = self.token_grid(batch, chunk=chunk)
        if token_mask is not None:
            valid = valid & token_mask
        h = self.fuse(tokens)
        feat, idx, ok, scores = self._pool(h, valid, ep, generator)
        emb, logits = self._finish(feat)
        return Output(emb, logits, idx, ok, scores)

    def _forward_nograd(self, batch: dict[str, torch.Tensor], *, token_mask: torch.Tensor | None, chunk: int,
                        generator: torch.Generator | None = None) -> Output:
        assert self.topk is not None
        with torch.no_grad():
            tokens, valid, ep = self.token_grid(batch, chunk=chunk)
        if token_mask is not None:
            valid = valid & token_mask
        h = self.fuse(tokens)  # grad reaches fuse and the scorer for every token, not the encoders
        scores = self.topk.scores(h)
        idx, ok = self._select(self._choice_scores(scores, generator), valid, ep)
        t = batch["window_valid"].shape[1]
        mod, pos = self.token_windows(idx, t)
        # flat window row of each selected (trial, position): inverse of (win_trial, win_pos)
        b = idx.shape[0]
        row_of = torch.full((b, t), -1, dtype=torch.long)
        row_of[batch["win_trial"], batch["win_pos"]] = torch.arange(batch["win_trial"].shape[0])
        rows = row_of.gather(1, pos)  # (B, K); -1 where padding was "selected"
        h_sel = h.new_zeros(b, self.topk.k, h.shape[-1])
        for mi, m in enumerate(self.config.modalities):
            want = (mod == mi) & ok & (rows >= 0)
            if want.any():
                tok = self.encode_windows(batch, m, rows[want])
                h_sel[want] = self.fuse(tok)
        # recomputed selected scores carry the encoders' gradient; same values as the no-grad ones
        s_sel = self.topk.scores(h_sel)
        placed = torch.zeros_like(scores).scatter_add(1, idx, s_sel * ok)
        is_sel = torch.zeros_like(scores).scatter_add(1, idx, ok.to(scores.dtype)) > 0
        scores = torch.where(is_sel, placed, scores)
        feat = self.topk.select(h, scores, valid, idx, ok, h_sel=h_sel)
        emb, logits = self._finish(feat)
        return Output(emb, logits, idx, ok, scores)

    # ---- text anchors -------------------------------------------------------------------
    def anchor_space(self, text: torch.Tensor) -> torch.Tensor:
        """Text embeddings (n, text_dim) -> unit vectors (n, d_obj) in the object space."""
        return F.normalize(text.to(self.text_proj.dtype) @ self.text_proj.T, dim=-1)
