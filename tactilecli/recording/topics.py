"""The toolkit's topic convention, one table: role -> (topic, message type).

The writer publishes on these topics, the built-in topic map ``tactilecli`` reads them, and
demonstration files (``tactilecli world demos``) add the ``demo_*`` roles.
"""

from __future__ import annotations

__all__ = ["TOPICS"]

TOPICS: dict[str, tuple[str, str]] = {
    "audio": ("/tactile/audio", "audio_common_msgs/msg/AudioDataStamped"),
    "audio_info": ("/tactile/audio_info", "audio_common_msgs/msg/AudioInfo"),
    "wrench": ("/franka/ee_wrench", "geometry_msgs/msg/WrenchStamped"),
    "wrench_k": ("/franka/ee_wrench_k", "geometry_msgs/msg/WrenchStamped"),
    "velocity": ("/franka/ee_velocity", "geometry_msgs/msg/TwistStamped"),
    "joints": ("/franka/joint_states", "sensor_msgs/msg/JointState"),
    "ep_event": ("/tactile/ep_event", "tactilecli_msgs/msg/EpEvent"),
    # demonstrations: the expert's commanded joint targets, the two cameras, the step's target
    # object (its body centre) and the segment's strategy (JSON)
    "demo_commands": ("/franka/joint_commands", "sensor_msgs/msg/JointState"),
    "demo_ext": ("/camera/ext/image/compressed", "sensor_msgs/msg/CompressedImage"),
    "demo_wrist": ("/camera/wrist/image/compressed", "sensor_msgs/msg/CompressedImage"),
    "demo_target": ("/task/target", "geometry_msgs/msg/PointStamped"),
    "demo_strategy": ("/task/strategy", "std_msgs/msg/String"),
}
