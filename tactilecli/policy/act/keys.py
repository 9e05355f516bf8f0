"""The policy's batch keys, named once (as LeRobot's ``OBS_STATE``, ``ACTION``): the dict keys of
a sampler's raw arrays (:meth:`~tactilecli.policy.data.DemoSampler.gather`, the runner's
observation), of :func:`~tactilecli.policy.act.processing.make_batch`'s tensors, of the
:class:`~tactilecli.features.normalizer.Normalizer`'s arrays, and what the model reads.

No imports: the torch-free data reader uses them too.
"""

from __future__ import annotations

__all__ = ["ACTION", "ACTION_IS_PAD", "CAMERAS", "CONTEXT", "EXT", "MEL", "OBJECT_REL", "OBJECT_XYZ", "QPOS", "REL_SCALE_M",
           "SEGMENT", "TCP",
           "WRIST"]

#: (B, 8) joints + gripper width; scaled to [-1, 1]
QPOS = "qpos"
#: (B, 9) TCP pose from forward kinematics (the ``state`` observation); scaled to [-1, 1]
TCP = "tcp"
#: (B, H, W, 3) uint8 raw, (B, 3, H, W) in [0, 1] in a batch: the external camera
EXT = "ext"
#: the wrist camera, as ``EXT``
WRIST = "wrist"
#: both cameras, in the order the model stacks them
CAMERAS = (EXT, WRIST)
#: (B, n_mics, bins, frames) log-mel of the last 1 s; standardised
MEL = "mel"
#: (B, context_dim) the object context
CONTEXT = "context"
#: (B, 3) the object position in metres; scaled to [-1, 1]
OBJECT_XYZ = "object_xyz"
#: (B, 3) the object position minus the TCP position (the ``state`` observation with
#: ``model.relative_position``), metres divided by ``REL_SCALE_M``: the object as the hand sees it
OBJECT_REL = "object_rel"
#: metres per unit of ``OBJECT_REL`` (a fixed scale: the table's reach is about +-0.5 m)
REL_SCALE_M = 0.25
#: (B, chunk, 8) the action chunk (training and validation); scaled to [-1, 1]
ACTION = "action"
#: (B, chunk) bool: the chunk's steps past the segment's end
ACTION_IS_PAD = "action_is_pad"
#: (B,) int: a raw sample's segment row (the sampler's, not the model's)
SEGMENT = "segment"
