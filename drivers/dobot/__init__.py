"""DOBOT Nova over the V4 TCP/IP protocol: the codec (commands, replies, ErrorIDs, RobotMode and SafetyState, the
1440-byte feedback packet), the dashboard client, the feedback reader, and `NovaDriver`.

The emulator in `sim.nova_controller` reuses this codec; nothing here imports the twin.
"""

from drivers.dobot.config import NovaConfig
from drivers.dobot.driver import NovaDriver
from drivers.dobot.feedback_clock import FeedbackClock

__all__ = ["NovaConfig", "NovaDriver", "FeedbackClock"]
