"""Configuration of the context-aware ACT policy (paper section 3.2, Appendix E).

Three dataclasses, each validated in ``__post_init__`` with messages that name the field:

- :class:`ACTConfig`   the model: shapes of the inputs, chunking, backbone, transformer, CVAE.
- :class:`PolicyTrainConfig` the optimisation: batch 32, Adam lr 4e-4, weight decay 1e-4, 50
  epochs, 80/20 split, augmentation strengths.
- :class:`PolicyConfig` both (sections ``model`` and ``train``), plus the context kind; this is
  what ``RUN/config.json`` holds.

``preset_config`` resolves a preset and ``section.field=value`` overrides (``model.dim=64``,
``train.lr=1e-3``) through the shared :mod:`tactilecli.config`, as the representation's
``resolve_config`` does.

Presets (``PRESETS``): ``default`` (the configuration the speed goal of <= 20 ms per chunk is
for), ``cpu`` (trains in minutes on a 2-core CPU), ``tiny`` (a smoke test: seconds on 2 cores,
learns nothing useful) and ``lerobot-size`` (the size of LeRobot's
default ACT: dim 512, ff 3200, 4 encoder layers, one decoder layer, ResNet18 widths and depth;
used only by the training-throughput benchmark).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from typing import Any

from tactilecli.config import apply_overrides, flatten_overrides, from_dict, to_dict
from tactilecli.errors import ConfigError

__all__ = [
    "ACTConfig",
    "ContextKind",
    "PRESETS",
    "PolicyConfig",
    "PolicyTrainConfig",
    "preset_config",
    "resolve_obs",
]


class ContextKind(str, Enum):
    """The object context a policy is conditioned on (paper section 4.4, six configurations).

    ``none``         no object embedding, object position only (baseline w/o context)
    ``no-position``  tactile object embedding, no object position (baseline w/o obj position)
    ``tactile``      learned tactile object embedding + position
    ``text``         mean text embedding of the decoded properties + position
    ``onehot``       one-hot of the properties predicted by the CE baseline + position
    ``oracle``       mean text embedding of the true properties + position
    """

    none = "none"
    no_position = "no-position"
    tactile = "tactile"
    text = "text"
    onehot = "onehot"
    oracle = "oracle"

    @property
    def uses_position(self) -> bool:
        return self is not ContextKind.no_position

    @property
    def uses_embedding(self) -> bool:
        return self is not ContextKind.none

    @property
    def needs_rep(self) -> bool:
        """Whether the context comes from a representation run (``--rep``)."""
        return self is not ContextKind.none


def _positive(name: str, value: int | float) -> None:
    if value <= 0:
        raise ConfigError(f"{name}={value!r}: expected a positive number")


@dataclass
class ACTConfig:
    """The ACT model with object context (shapes: B batch, C chunk, D dim).

    Inputs per step: qpos (8,) scaled to [-1, 1]; two RGB cameras (3, H, W) in [0, 1];
    a log-mel window (n_mics, mel_bins, mel_frames) of 1 s; a time-invariant object context
    (context_dim,) and the object position (3,) in metres, scaled to [-1, 1].
    Output: a chunk of ``chunk_size`` actions (7 joint targets in rad + gripper width in m),
    scaled to [-1, 1].

    Args:
        state_dim: proprioception width: 7 joints + the gripper width.
        action_dim: action width: 7 joint targets + the gripper width.
        image_size: camera images as [H, W] pixels, each >= 32 (set from the dataset).
        n_mics: microphones of the log-mel window (set from the dataset).
        mel_bins: mel bands of the window (set from the dataset).
        mel_frames: frames of the 1 s window (set from the dataset).
        context_dim: width of the object context (0: no object embedding, context ``none``; set
            from the context provider).
        use_position: condition on the object position (set from the context kind).
        use_vibro: add the online vibrotactile token.
        obs: ``vision`` (both cameras, the paper's policy) or ``state`` (no cameras: the joints,
            the gripper width and the TCP pose from forward kinematics).
        tcp_dim: width of the TCP pose of the ``state`` observation (xyz + two rotation columns).
        relative_position: ``state`` observation only: add the context's object position minus the
            TCP position (3 values, in units of 0.25 m) to the proprioception, so that the
            hand-to-object offset a grasp must close is an input rather than a difference the
            network has to learn from two differently scaled encodings. Needs a position (off for
            the ``no-position`` context).
        tcp_action: ``state`` observation only: each predicted action also carries the TCP pose of
            its joint targets (forward kinematics): its position relative to the context's object
            position (in the base frame without a position, context ``no-position``) and two
            rotation columns; ``action_dim`` becomes 8 + 9. A rollout executes the TCP pose, solved
            by IK from the predicted joints (which keep the posture family): the grasp is aimed
            in the object's frame instead of through the joints' nonlinear map (docs/policy.md,
            "Object-frame actions").
        tcp_blend: with ``tcp_action``, each action also carries the TCP position in the base frame
            (3 more values, ``action_dim`` 8 + 9 + 3), and a rollout executes a blend of the two
            positions: the object frame while the predicted hand is within ``blend_near_m``
            (horizontally) of the object's context position, the base frame beyond
            ``blend_far_m``, linear between. The approach and grasp are aimed in the object's
            frame, the places (fixed in the scene) in the base frame. Off without a position.
        blend_near_m: see ``tcp_blend``.
        blend_far_m: see ``tcp_blend``; > ``blend_near_m``.
        chunk_size: actions predicted per query (15 Hz control).
        n_action_steps: actions of a chunk executed before the next query; <= ``chunk_size``.
        temporal_ensemble_coeff: ACT's m in w_i = exp(-m i) (query every step and average the
            overlapping chunks); null: off.
        ensemble_window: steps (about 1 s at 15 Hz) an ensembled prediction stays in the average.
        idle_window: leading chunk steps that must hold still for a chunk to count as idle.
        backbone_widths: channels of the image ResNet's stages (trained from scratch, stride 32).
        backbone_blocks: BasicBlocks per stage, as many as ``backbone_widths``.
        backbone_stem: channels of the ResNet's stem.
        vibro_widths: channels of the vibrotactile CNN's blocks (two 3x3 convs, 2x2 average pool).
        vibro_dim: width of the vibrotactile token (D_vibro of the paper).
        dim: transformer width; a multiple of ``n_heads``.
        n_heads: attention heads.
        ff_dim: feed-forward width.
        n_encoder_layers: transformer encoder layers.
        n_decoder_layers: transformer decoder layers; every layer is used (docs/policy.md,
            tonyzhaozh/act#25).
        dropout: transformer dropout, 0 <= p < 1.
        pre_norm: pre-LayerNorm transformer layers (ACT's default is post-norm).
        n_wrist_tokens: proprioception queries over the wrist-camera tokens.
        n_object_tokens: object-position queries over the external-camera tokens.
        position_frequencies: Fourier features per coordinate of the xyz embedding.
        use_vae: train the CVAE encoder (ACT); off: a deterministic policy.
        latent_dim: width of the CVAE latent.
        n_vae_encoder_layers: layers of the CVAE encoder.
        kl_weight: weight of the KL term of the loss.
    """

    # inputs
    state_dim: int = 8
    action_dim: int = 8
    image_size: tuple[int, int] = (96, 96)
    n_mics: int = 2
    mel_bins: int = 64
    mel_frames: int = 139
    context_dim: int = 0  # 0: no object embedding (context "none")
    use_position: bool = True
    use_vibro: bool = True
    # "vision": both cameras (the paper's policy); "state": no cameras, the joints + gripper width
    # and the TCP pose from forward kinematics (tcp_dim = xyz + two rotation columns)
    obs: str = "vision"
    tcp_dim: int = 9
    relative_position: bool = False
    tcp_action: bool = False
    tcp_blend: bool = False
    blend_near_m: float = 0.10
    blend_far_m: float = 0.20
    # chunking and execution (15 Hz control)
    chunk_size: int = 64
    n_action_steps: int = 32
    temporal_ensemble_coeff: float | None = None
    ensemble_window: int = 16
    idle_window: int = 32
    # image backbone: a ResNet trained from scratch (BasicBlocks, stride 32 overall)
    backbone_widths: tuple[int, ...] = (32, 64, 128, 256)
    backbone_blocks: tuple[int, ...] = (1, 1, 1, 1)
    backbone_stem: int = 32
    # vibrotactile encoder: PANN-style CNN (conv blocks of two 3x3 convs, 2x2 average pooling)
    vibro_widths: tuple[int, ...] = (16, 32, 64, 128)
    vibro_dim: int = 256  # D_vibro of the paper
    # transformer
    dim: int = 256
    n_heads: int = 8
    ff_dim: int = 1024
    n_encoder_layers: int = 4
    n_decoder_layers: int = 2  # every layer is used (see docs/policy.md, tonyzhaozh/act#25)
    dropout: float = 0.1
    pre_norm: bool = False
    # object-centric tokens
    n_wrist_tokens: int = 8  # proprioception queries over wrist-camera tokens
    n_object_tokens: int = 8  # object-position queries over external-camera tokens
    position_frequencies: int = 8  # Fourier features per coordinate for the xyz embedding
    # CVAE
    use_vae: bool = True
    latent_dim: int = 32
    n_vae_encoder_layers: int = 4
    kl_weight: float = 10.0

    def __post_init__(self) -> None:
        self.image_size = tuple(int(v) for v in self.image_size)  # type: ignore[assignment]  # (H, W) from a list
        self.backbone_widths = tuple(int(v) for v in self.backbone_widths)
        self.backbone_blocks = tuple(int(v) for v in self.backbone_blocks)
        self.vibro_widths = tuple(int(v) for v in self.vibro_widths)
        for name in ("state_dim", "action_dim", "n_mics", "mel_bins", "mel_frames", "chunk_size",
                     "n_action_steps", "dim", "n_heads", "ff_dim", "n_encoder_layers",
                     "n_decoder_layers", "n_wrist_tokens", "n_object_tokens", "latent_dim",
                     "vibro_dim", "backbone_stem", "position_frequencies"):
            _positive(f"model.{name}", getattr(self, name))
        if self.obs not in ("vision", "state"):
            raise ConfigError(f"model.obs={self.obs!r}: expected 'vision' or 'state'")
        if self.relative_position and self.obs != "state":
            raise ConfigError("model.relative_position applies to model.obs 'state' only (a vision policy sees the object)")
        if self.tcp_action and self.obs != "state":
            raise ConfigError("model.tcp_action applies to model.obs 'state' only")
        if self.tcp_blend and not self.tcp_action:
            raise ConfigError("model.tcp_blend=true needs model.tcp_action=true (it blends the TCP positions)")
        if self.tcp_blend and not (0 <= self.blend_near_m < self.blend_far_m):
            raise ConfigError(f"model.blend_near_m={self.blend_near_m}, blend_far_m={self.blend_far_m}: "
                              "expected 0 <= near < far (metres)")
        want = 8 + (self.tcp_dim if self.tcp_action else 0) + (3 if self.tcp_blend else 0)
        if self.action_dim != want:
            extra = ", + 9 TCP pose with model.tcp_action" if self.tcp_action else ""
            extra += ", + 3 base-frame position with model.tcp_blend" if self.tcp_blend else ""
            raise ConfigError(f"model.action_dim={self.action_dim}: expected {want} (8 = 7 joints + gripper{extra})")
        for name in ("tcp_dim", "ensemble_window", "idle_window"):
            _positive(f"model.{name}", getattr(self, name))
        if self.context_dim < 0:
            raise ConfigError(f"model.context_dim={self.context_dim}: expected >= 0")
        if len(self.image_size) != 2 or min(self.image_size) < 32:
            raise ConfigError(f"model.image_size={list(self.image_size)}: expected [H, W], each >= 32")
        if self.n_action_steps > self.chunk_size:
            raise ConfigError(
                f"model.n_action_steps={self.n_action_steps} > chunk_size={self.chunk_size}: "
                "cannot execute more actions than a chunk holds"
            )
        if self.dim % self.n_heads:
            raise ConfigError(f"model.dim={self.dim} is not a multiple of n_heads={self.n_heads}")
        if len(self.backbone_widths) != len(self.backbone_blocks) or not self.backbone_widths:
            raise ConfigError(
                f"model.backbone_widths has {len(self.backbone_widths)} stages but "
                f"backbone_blocks has {len(self.backbone_blocks)}: expected the same non-zero number"
            )
        if not self.vibro_widths:
            raise ConfigError("model.vibro_widths is empty: expected at least one conv block")
        if not 0.0 <= self.dropout < 1.0:
            raise ConfigError(f"model.dropout={self.dropout}: expected 0 <= dropout < 1")
        if self.temporal_ensemble_coeff is not None and self.temporal_ensemble_coeff < 0:
            raise ConfigError(
                f"model.temporal_ensemble_coeff={self.temporal_ensemble_coeff}: expected >= 0 or null"
            )


@dataclass
class PolicyTrainConfig:
    """Optimisation and augmentation of ``train-policy`` (Appendix E); the ``train`` section.

    (Named apart from the representation's :class:`tactilecli.train.config.TrainConfig`.)

    Args:
        batch_size: samples (steps with their action chunk) per batch.
        lr: Adam learning rate.
        weight_decay: Adam weight decay, >= 0.
        epochs: passes over the training samples (or ``max_steps_per_epoch`` batches).
        val_fraction: share of the episodes held out for validation (split by episode, so no
            episode is in both); 0 < f < 1.
        include_failed: train on segments the expert failed too (default: left out).
        grad_clip: gradient-norm clip.
        bf16: autocast the forward pass to bfloat16 on CPU.
        max_steps_per_epoch: cap on the batches of an epoch (null: every training sample once).
        color_jitter: brightness/contrast/saturation factors drawn in 1 +- this.
        shift_px: random translation of each image by up to this many pixels (replicated border).
        rotation_deg: random rotation of each image up to this many degrees (off: fixed cameras;
            a shift keeps the object-in-image cue).
        lr_schedule: ``cosine`` (decay to ``lr_min_fraction`` x lr over the run) or ``constant``.
        lr_min_fraction: the cosine schedule's final fraction of ``lr``, 0 to 1.
        image_noise_std: Gaussian noise on the [0, 1] images.
        qpos_noise_std: Gaussian noise on the [-1, 1] scaled proprioception (and TCP pose).
        position_noise_std: Gaussian noise on the [-1, 1] scaled object positions.
        mel_stripes: SpecAugment-style stripes dropped per axis (time and frequency).
        mel_stripe_width: the widest stripe, in bins or frames.
        mel_dropout: probability of replacing a sample's whole log-mel window by the training mean
            (0 once standardised), 0 to 1 (0: off, the paper's setting). A state policy leans on
            the window's recent history, which its own rollouts change (docs/policy.md).
        mel_jitter_steps: give each training sample the log-mel window of up to this many steps
            earlier in its segment (uniform, 0 included; 0: off, the paper's setting): a rollout's
            timing differs from the demonstrator's, and the window should not serve as a clock.
        augment: apply the augmentations above (training only).
    """

    batch_size: int = 32
    lr: float = 4e-4
    weight_decay: float = 1e-4
    epochs: int = 50
    val_fraction: float = 0.2
    include_failed: bool = False
    grad_clip: float = 10.0
    bf16: bool = False
    max_steps_per_epoch: int | None = None
    # augmentation (training only)
    color_jitter: float = 0.2
    shift_px: int = 4
    rotation_deg: float = 0.0
    lr_schedule: str = "cosine"
    lr_min_fraction: float = 0.05
    image_noise_std: float = 0.02
    qpos_noise_std: float = 0.01
    position_noise_std: float = 0.01
    mel_stripes: int = 2
    mel_stripe_width: int = 8
    mel_dropout: float = 0.0
    mel_jitter_steps: int = 0
    augment: bool = True

    def __post_init__(self) -> None:
        for name in ("batch_size", "lr", "epochs"):
            _positive(f"train.{name}", getattr(self, name))
        if not 0.0 < self.val_fraction < 1.0:
            raise ConfigError(f"train.val_fraction={self.val_fraction}: expected 0 < value < 1")
        if self.weight_decay < 0:
            raise ConfigError(f"train.weight_decay={self.weight_decay}: expected >= 0")
        if self.max_steps_per_epoch is not None:
            _positive("train.max_steps_per_epoch", self.max_steps_per_epoch)
        if self.lr_schedule not in ("cosine", "constant"):
            raise ConfigError(f"train.lr_schedule={self.lr_schedule!r}: expected 'cosine' or 'constant'")
        if not 0.0 <= self.lr_min_fraction <= 1.0:
            raise ConfigError(f"train.lr_min_fraction={self.lr_min_fraction}: expected 0 to 1")
        if not 0.0 <= self.mel_dropout <= 1.0:
            raise ConfigError(f"train.mel_dropout={self.mel_dropout}: expected 0 to 1")
        for name in ("color_jitter", "shift_px", "rotation_deg", "image_noise_std", "qpos_noise_std",
                     "position_noise_std", "mel_stripes", "mel_stripe_width", "mel_jitter_steps"):
            if getattr(self, name) < 0:
                raise ConfigError(f"train.{name}={getattr(self, name)}: expected >= 0")


@dataclass
class PolicyConfig:
    """Everything a run needs; saved resolved as ``RUN/config.json`` (its ``policy`` object).

    Args:
        context: the object context the policy is conditioned on (:class:`ContextKind`).
        preset: the preset the run was resolved from.
        seed: seed of the validation split, the initialisation and the augmentation.
        model: the ACT model (:class:`ACTConfig`), overrides ``model.FIELD=VALUE``.
        train: the optimisation (:class:`PolicyTrainConfig`), overrides ``train.FIELD=VALUE``.
    """

    context: ContextKind = ContextKind.tactile
    preset: str = "default"
    seed: int = 0
    model: ACTConfig = field(default_factory=ACTConfig)
    train: PolicyTrainConfig = field(default_factory=PolicyTrainConfig)

    def to_dict(self) -> dict[str, Any]:
        return to_dict(self)

    @classmethod
    def from_dict(cls, doc: dict[str, Any], *, source: str = "config") -> PolicyConfig:
        """The inverse of :meth:`to_dict`; a missing field takes its default, an unknown one (or
        a value of the wrong type) is one ConfigError line naming ``source``."""
        return from_dict(cls, doc, source=source)


#: Overrides per preset, applied on top of the dataclass defaults.
PRESETS: dict[str, dict[str, dict[str, Any]]] = {
    "default": {"model": {}, "train": {}},
    "cpu": {
        "model": {
            "dim": 128, "n_heads": 4, "ff_dim": 512, "n_encoder_layers": 2, "n_decoder_layers": 2,
            "n_vae_encoder_layers": 2, "backbone_widths": (16, 32, 64, 128), "backbone_stem": 16,
            "vibro_widths": (8, 16, 32, 64), "vibro_dim": 128,
        },
        "train": {"epochs": 8, "max_steps_per_epoch": 40},
    },
    # a smoke test: trains in seconds on 2 cores, learns nothing useful
    "tiny": {
        "model": {
            "dim": 32, "n_heads": 2, "ff_dim": 64, "n_encoder_layers": 1, "n_decoder_layers": 2,
            "n_vae_encoder_layers": 1, "backbone_widths": (8, 8, 16, 16), "backbone_stem": 8,
            "vibro_widths": (4, 8), "vibro_dim": 16, "chunk_size": 16, "n_action_steps": 8,
            "n_object_tokens": 2, "n_wrist_tokens": 8,
        },
        "train": {"epochs": 2, "batch_size": 8, "max_steps_per_epoch": 4},
    },
    # No cameras: joints, gripper width, TCP pose (FK) and the object context. A 32-step chunk
    # (2.1 s at 15 Hz) re-planned every 8 steps (0.53 s); every segment's 40 idle steps hold whole
    # chunks. Trains in minutes on 2 cores. Proprioception noise of 0.3 (scaled units, about
    # 2.5-8 cm at the hand): in the demos the arm's state already says where the object is (the
    # arm is on its way there), and with the default 0.01 a policy followed the object context
    # less the further it was along (docs/policy.md, "Proprioception noise").
    "state": {
        "model": {
            "obs": "state", "dim": 128, "n_heads": 4, "ff_dim": 512, "n_encoder_layers": 2, "n_decoder_layers": 2,
            "n_vae_encoder_layers": 2, "chunk_size": 32, "n_action_steps": 8, "idle_window": 32,
            "use_vibro": False, "vibro_widths": (8, 16, 32, 64), "vibro_dim": 128, "dropout": 0.1,
            "relative_position": True, "position_frequencies": 2,
        },
        "train": {"epochs": 40, "lr": 1e-3, "batch_size": 64, "max_steps_per_epoch": 150, "qpos_noise_std": 0.3},
    },
    "lerobot-size": {
        "model": {
            "dim": 512, "n_heads": 8, "ff_dim": 3200, "n_encoder_layers": 4, "n_decoder_layers": 1,
            "n_vae_encoder_layers": 4, "backbone_widths": (64, 128, 256, 512),
            "backbone_blocks": (2, 2, 2, 2), "backbone_stem": 64, "image_size": (128, 128),
        },
        "train": {},
    },
}


OBS_KINDS: tuple[str, ...] = ("vision", "state")


def resolve_obs(preset: str, obs: str | None, overrides: dict[str, Any] | None) -> tuple[str, dict[str, Any]]:
    """``--obs`` on top of ``--preset``: ``state`` turns the default ``cpu`` preset into the
    ``state`` preset and sets ``model.obs`` for any other; ``vision`` with the ``state`` preset is
    a contradiction. Returns (preset, overrides as dotted keys, :func:`tactilecli.config.flatten_overrides`)."""
    out = flatten_overrides(overrides)
    if obs is None:
        return preset, out
    if obs not in OBS_KINDS:
        raise ConfigError(f"--obs {obs!r}: expected one of {', '.join(OBS_KINDS)}")
    if obs == "vision" and preset == "state":
        raise ConfigError("--obs vision with --preset state: the state preset has no cameras; pick a vision preset")
    if obs == "state" and preset == "cpu":
        preset = "state"
    out["model.obs"] = obs
    return preset, out


def preset_config(
    preset: str,
    *,
    context: ContextKind | str,
    seed: int = 0,
    overrides: dict[str, Any] | None = None,
    data: dict[str, Any] | None = None,
) -> PolicyConfig:
    """Resolve a preset, data-derived shapes (``data``: model fields) and user overrides.

    ``overrides`` are ``section.field=value`` keys (``{"model.dim": 64, "train.lr": 1e-3}``;
    section mappings ``{"model": {...}, "train": {...}}`` work too); an unknown section or field,
    or a value of the wrong type, is one :class:`ConfigError` line naming it.
    """
    if preset not in PRESETS:
        raise ConfigError(f"--preset {preset!r}: expected one of {', '.join(PRESETS)}")
    try:
        kind = ContextKind(context)
    except ValueError:
        choices = "|".join(k.value for k in ContextKind)
        raise ConfigError(f"--context {context!r}: expected one of {choices}") from None
    spec: dict[str, dict[str, Any]] = {"model": {**PRESETS[preset]["model"], **(data or {})},
                                       "train": dict(PRESETS[preset]["train"])}
    apply_overrides(PolicyConfig, spec, overrides)
    spec["model"]["use_position"] = kind.uses_position
    if not kind.uses_position:  # the offset to the object would give the position away
        spec["model"]["relative_position"] = False
        spec["model"]["tcp_blend"] = False  # no object frame to blend with
    if spec["model"].get("tcp_action"):
        spec["model"]["action_dim"] = 8 + int(spec["model"].get("tcp_dim", 9)) + 3 * bool(spec["model"].get("tcp_blend"))
    return from_dict(PolicyConfig, {"context": kind, "preset": preset, "seed": seed, **spec})
