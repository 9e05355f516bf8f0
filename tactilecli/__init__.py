"""tactilecli: robot tactile interactive perception toolkit.

Recordings (MCAP, rosbag) -> windows and log-mel features -> object embeddings aligned with
text descriptions of physical properties -> context-aware manipulation policies.
"""

from tactilecli.errors import TactileError

__all__ = ["TactileError", "__version__"]

__version__ = "0.1.0"
