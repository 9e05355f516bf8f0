"""The context-aware Action Chunking Transformer (paper section 3.2 and Appendix E, Fig. 9).

ACT (Zhao et al. 2023) with a CVAE and a transformer encoder-decoder, extended as the paper
describes:

- a time-invariant **object context** (object embedding ++ a Fourier positional embedding of
  the object's x, y, z) projected to one token and applied **FiLM-style** (per-channel scale and
  shift) to every observation stream: both cameras' feature maps, proprioception and the
  vibrotactile token;
- **object-centric visual tokens**: the object-position embedding (plus learned offsets) forms
  ``n_object_tokens`` queries that attend over the external-camera tokens;
- **wrist tokens**: the proprioception embedding (plus learned offsets) forms 8 queries that
  attend over the wrist-camera tokens;
- a **vibrotactile token**: a 1 s log-mel window through a PANN-style CNN (D_vibro = 256)
  projected to the model dimension.

Encoder tokens (S = 3 + n_object_tokens + n_wrist_tokens + use_vibro):
``[latent z, context, proprio, object-centric x n_obj, wrist x n_wrist, (vibro)]``.
The decoder has ``chunk_size`` learned queries; **every decoder layer is used** (the output of
the last one feeds the action head), unlike the original ACT code which read the first layer's
output only (tonyzhaozh/act#25).

With ``obs="state"`` there are no cameras: no backbone and no pools; the proprioception token
embeds the joints, gripper width and the TCP pose from forward kinematics (``batch["tcp"]``,
scaled), so the tokens are ``[latent z, context, proprio, (vibro)]``.

Shapes: B batch, C chunk_size, D dim. ``forward(batch)`` returns ``(loss, loss_dict)`` with
L1 on non-padded actions + ``kl_weight`` * KL; ``predict_chunk(batch)`` returns (B, C, 8).
"""

from __future__ import annotations

import math

import torch
from torch import nn

from tactilecli.errors import ConfigError
from tactilecli.policy.act.backbone import Cnn14Encoder, ResNet
from tactilecli.policy.act.configuration import ACTConfig
from tactilecli.policy.act.keys import (
    ACTION,
    ACTION_IS_PAD,
    CONTEXT,
    EXT,
    MEL,
    OBJECT_REL,
    OBJECT_XYZ,
    QPOS,
    TCP,
    WRIST,
)

__all__ = ["ContextACT", "fourier_xyz", "sine_position_2d"]


def sine_position_2d(h: int, w: int, dim: int) -> torch.Tensor:
    """DETR-style fixed 2-D sine embedding, (h * w, dim), row-major over the feature map."""
    half = dim // 2
    quarter = half // 2
    freqs = 1.0 / (10000 ** (torch.arange(quarter, dtype=torch.float32) / max(quarter, 1)))
    ys = (torch.arange(h, dtype=torch.float32) + 0.5) / h * 2 * math.pi
    xs = (torch.arange(w, dtype=torch.float32) + 0.5) / w * 2 * math.pi
    ey = torch.cat([torch.sin(ys[:, None] * freqs), torch.cos(ys[:, None] * freqs)], dim=1)  # (h, half)
    ex = torch.cat([torch.sin(xs[:, None] * freqs), torch.cos(xs[:, None] * freqs)], dim=1)  # (w, half)
    pos = torch.cat([ey[:, None, :].expand(h, w, -1), ex[None, :, :].expand(h, w, -1)], dim=2)
    out = torch.zeros(h * w, dim)
    out[:, : pos.shape[2]] = pos.reshape(h * w, -1)
    return out


def sine_position_1d(n: int, dim: int) -> torch.Tensor:
    """Fixed 1-D sine embedding, (n, dim)."""
    pos = torch.arange(n, dtype=torch.float32)[:, None]
    div = torch.exp(torch.arange(0, dim, 2, dtype=torch.float32) * (-math.log(10000.0) / dim))
    out = torch.zeros(n, dim)
    out[:, 0::2] = torch.sin(pos * div)
    out[:, 1::2] = torch.cos(pos * div)[:, : out[:, 1::2].shape[1]]
    return out


def fourier_xyz(xyz: torch.Tensor, n_freq: int) -> torch.Tensor:
    """Fourier features of scaled positions: (B, 3) in [-1, 1] -> (B, 3 + 6 * n_freq)."""
    freqs = (2.0 ** torch.arange(n_freq, dtype=xyz.dtype, device=xyz.device)) * math.pi
    angles = xyz[..., None] * freqs  # (B, 3, n_freq)
    return torch.cat([xyz, torch.sin(angles).flatten(-2), torch.cos(angles).flatten(-2)], dim=-1)


class _CrossAttentionPool(nn.Module):
    """Queries attend over a token set: (B, Q, D) x (B, N, D) -> (B, Q, D), with an FFN."""

    def __init__(self, dim: int, n_heads: int, ff_dim: int, dropout: float) -> None:
        super().__init__()
        self.attn = nn.MultiheadAttention(dim, n_heads, dropout=dropout, batch_first=True)
        self.norm1 = nn.LayerNorm(dim)
        self.ff = nn.Sequential(nn.Linear(dim, ff_dim), nn.GELU(), nn.Linear(ff_dim, dim))
        self.norm2 = nn.LayerNorm(dim)

    def forward(self, queries: torch.Tensor, tokens: torch.Tensor, pos: torch.Tensor) -> torch.Tensor:
        out, _ = self.attn(queries, tokens + pos, tokens, need_weights=False)
        x = self.norm1(queries + out)
        return self.norm2(x + self.ff(x))


class ContextACT(nn.Module):
    """ACT with object context; see the module docstring for the token layout."""

    vae_pos: torch.Tensor  # a buffer (register_buffer in __init__, with the CVAE encoder)

    def __init__(self, config: ACTConfig) -> None:
        super().__init__()
        if config.context_dim == 0 and not config.use_position:
            raise ConfigError(
                "policy config: context_dim=0 with use_position=false: the policy would have no "
                "object to act on; expected an object embedding, a position, or both"
            )
        self.config = c = config
        d = c.dim
        self.vision = c.obs == "vision"
        # observation encoders
        if self.vision:
            self.backbone = ResNet(c.backbone_widths, c.backbone_blocks, c.backbone_stem)
            self.feat_proj = nn.Conv2d(self.backbone.out_channels, d, 1)
            fh, fw = self.backbone.feature_shape(*c.image_size)
            self.register_buffer("image_pos", sine_position_2d(fh, fw, d), persistent=False)
            self.camera_embed = nn.Parameter(torch.zeros(2, d))  # ext, wrist
        # proprioception: the joints + gripper width, and for "state" also the TCP pose
        # (+ the object's offset from the TCP with relative_position)
        self.relative = (not self.vision) and c.relative_position and c.use_position
        self.proprio_proj = nn.Linear(c.state_dim + (0 if self.vision else c.tcp_dim) + 3 * int(self.relative), d)
        self.vibro = Cnn14Encoder(c.n_mics, c.vibro_widths, c.vibro_dim) if c.use_vibro else None
        self.vibro_proj = nn.Linear(c.vibro_dim, d) if c.use_vibro else None
        # object context: embedding ++ Fourier(xyz) -> one D vector
        pos_in = 3 + 6 * c.position_frequencies
        self.pos_embed = nn.Sequential(nn.Linear(pos_in, d), nn.GELU(), nn.Linear(d, d)) if c.use_position else None
        ctx_in = c.context_dim + (d if c.use_position else 0)
        self.context_mlp = nn.Sequential(nn.Linear(ctx_in, d), nn.GELU(), nn.Linear(d, d))
        n_film = 3 + int(c.use_vibro)  # ext, wrist, proprio, vibro
        self.film = nn.Linear(d, 2 * d * n_film)
        nn.init.zeros_(self.film.weight)  # FiLM starts as the identity
        nn.init.zeros_(self.film.bias)
        # object-centric and wrist token pools (vision only)
        if self.vision:
            self.object_queries = nn.Parameter(torch.randn(c.n_object_tokens, d) * 0.02)
            self.object_pool = _CrossAttentionPool(d, c.n_heads, c.ff_dim, c.dropout)
            self.wrist_queries = nn.Parameter(torch.randn(c.n_wrist_tokens, d) * 0.02)
            self.wrist_pool = _CrossAttentionPool(d, c.n_heads, c.ff_dim, c.dropout)
        # CVAE encoder over [CLS, qpos, actions]
        self.latent_out = nn.Linear(c.latent_dim, d)
        if c.use_vae:
            self.vae_cls = nn.Parameter(torch.zeros(1, 1, d))
            self.vae_qpos = nn.Linear(c.state_dim, d)
            self.vae_action = nn.Linear(c.action_dim, d)
            self.register_buffer("vae_pos", sine_position_1d(c.chunk_size + 2, d), persistent=False)
            self.vae_encoder = nn.TransformerEncoder(self._enc_layer(), c.n_vae_encoder_layers, enable_nested_tensor=False)
            self.vae_head = nn.Linear(d, 2 * c.latent_dim)
        # transformer encoder-decoder
        pooled = c.n_object_tokens + c.n_wrist_tokens if self.vision else 0
        self.n_tokens = 3 + pooled + int(c.use_vibro)
        self.token_pos = nn.Parameter(torch.randn(self.n_tokens, d) * 0.02)
        self.encoder = nn.TransformerEncoder(
            self._enc_layer(), c.n_encoder_layers, norm=nn.LayerNorm(d) if c.pre_norm else None,
            enable_nested_tensor=False,
        )
        dec_layer = nn.TransformerDecoderLayer(d, c.n_heads, c.ff_dim, c.dropout, activation="relu",
                                               batch_first=True, norm_first=c.pre_norm)
        self.decoder = nn.TransformerDecoder(dec_layer, c.n_decoder_layers, norm=nn.LayerNorm(d))
        self.query_pos = nn.Parameter(torch.randn(c.chunk_size, d) * 0.02)
        self.action_head = nn.Linear(d, c.action_dim)

    def _enc_layer(self) -> nn.TransformerEncoderLayer:
        c = self.config
        return nn.TransformerEncoderLayer(c.dim, c.n_heads, c.ff_dim, c.dropout, activation="relu",
                                          batch_first=True, norm_first=c.pre_norm)

    # -- pieces -------------------------------------------------------------------------------
    def _camera_tokens(self, images: torch.Tensor) -> torch.Tensor:
        """(2B, 3, H, W) -> (2B, h*w, D)."""
        # channels_last lets oneDNN run the convolutions without layout reorders (~5-10% of a
        # LeRobot-size training step on CPU); weights stay in the default layout.
        feat = self.feat_proj(self.backbone(images.contiguous(memory_format=torch.channels_last)))  # (2B, D, h, w)
        return feat.flatten(2).transpose(1, 2)

    def _context(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        parts: list[torch.Tensor] = []
        if self.config.context_dim:
            parts.append(batch[CONTEXT])
        pos = None
        if self.pos_embed is not None:
            pos = self.pos_embed(fourier_xyz(batch[OBJECT_XYZ], self.config.position_frequencies))
            parts.append(pos)
        ctx = self.context_mlp(torch.cat(parts, dim=-1))  # (B, D)
        return ctx, (pos if pos is not None else ctx)

    def encode_latent(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor | None, torch.Tensor | None]:
        """CVAE posterior during training (actions given), else the prior mean z = 0."""
        qpos = batch[QPOS]
        b = qpos.shape[0]
        if not (self.config.use_vae and self.training and ACTION in batch):
            return torch.zeros(b, self.config.latent_dim, device=qpos.device, dtype=qpos.dtype), None, None
        tokens = torch.cat([self.vae_cls.expand(b, -1, -1), self.vae_qpos(qpos)[:, None],
                            self.vae_action(batch[ACTION])], dim=1) + self.vae_pos
        pad = batch.get(ACTION_IS_PAD)
        mask = None
        if pad is not None:
            mask = torch.cat([torch.zeros(b, 2, dtype=torch.bool, device=qpos.device), pad], dim=1)
        out = self.vae_encoder(tokens, src_key_padding_mask=mask)[:, 0]
        mu, logvar = self.vae_head(out).chunk(2, dim=-1)
        z = mu + torch.randn_like(mu) * torch.exp(0.5 * logvar)
        return z, mu, logvar

    def decode_actions(self, batch: dict[str, torch.Tensor], z: torch.Tensor) -> torch.Tensor:
        """Observation tokens + latent -> (B, C, action_dim)."""
        c = self.config
        qpos = batch[QPOS]
        b = qpos.shape[0]
        ctx, query_seed = self._context(batch)
        film = self.film(ctx).view(b, -1, 2, c.dim)  # (B, n_film, 2, D)
        gamma, beta = 1.0 + film[:, :, 0], film[:, :, 1]
        if self.vision:
            state = qpos
        else:
            state = torch.cat([qpos, batch[TCP], batch[OBJECT_REL]] if self.relative else [qpos, batch[TCP]], dim=-1)
        proprio = self.proprio_proj(state) * gamma[:, 2] + beta[:, 2]  # (B, D)
        tokens = [self.latent_out(z)[:, None], ctx[:, None], proprio[:, None]]
        if self.vision:
            cams = self._camera_tokens(torch.cat([batch[EXT], batch[WRIST]], dim=0))  # (2B, N, D)
            ext = cams[:b] * gamma[:, 0, None] + beta[:, 0, None] + self.camera_embed[0]
            wrist = cams[b:] * gamma[:, 1, None] + beta[:, 1, None] + self.camera_embed[1]
            obj_tokens = self.object_pool(self.object_queries[None] + query_seed[:, None], ext, self.image_pos)
            wrist_tokens = self.wrist_pool(self.wrist_queries[None] + proprio[:, None], wrist, self.image_pos)
            tokens += [obj_tokens, wrist_tokens]
        if self.vibro is not None and self.vibro_proj is not None:
            vib = self.vibro_proj(self.vibro(batch[MEL])) * gamma[:, 3] + beta[:, 3]
            tokens.append(vib[:, None])
        memory = self.encoder(torch.cat(tokens, dim=1) + self.token_pos)  # (B, S, D)
        queries = self.query_pos[None].expand(b, -1, -1)
        hs = self.decoder(queries, memory)  # output of the last decoder layer (every layer used)
        return self.action_head(hs)

    # -- public -------------------------------------------------------------------------------
    def forward(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, dict[str, float]]:
        """Training loss: masked L1 over the chunk + kl_weight * KL(q(z|a, s) || N(0, I))."""
        z, mu, logvar = self.encode_latent(batch)
        pred = self.decode_actions(batch, z)
        target = batch[ACTION]
        pad = batch.get(ACTION_IS_PAD)
        err = (pred.float() - target.float()).abs()
        if pad is not None:
            keep = (~pad).unsqueeze(-1).to(err.dtype)
            l1 = (err * keep).sum() / (keep.sum() * err.shape[-1]).clamp_min(1.0)
        else:
            l1 = err.mean()
        loss = l1
        kl = torch.zeros((), device=l1.device)
        if mu is not None and logvar is not None:
            kl = (-0.5 * (1 + logvar - mu.pow(2) - logvar.exp())).sum(-1).mean().float()
            loss = l1 + self.config.kl_weight * kl
        return loss, {"l1": float(l1.detach()), "kl": float(kl.detach())}

    @torch.inference_mode()  # cheaper than no_grad per op: what a 3 ms chunk needs
    def predict_chunk(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """(B, C, action_dim) scaled actions with z = 0 (the prior mean), in eval mode.

        A model already in eval mode (the runner's) is not switched: ``eval()`` and ``train()``
        walk every submodule, which cost about as much as the whole state-preset chunk."""
        z = torch.zeros(batch[QPOS].shape[0], self.config.latent_dim, dtype=batch[QPOS].dtype,
                        device=batch[QPOS].device)
        if not self.training:
            return self.decode_actions(batch, z)
        self.eval()
        try:
            return self.decode_actions(batch, z)
        finally:
            self.train()
