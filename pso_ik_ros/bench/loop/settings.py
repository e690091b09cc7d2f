"""What the loop bench runs with: the node's command line and names, the paths it sends, the
time limits, and :class:`Settings` (what one run does)."""
from __future__ import annotations

from dataclasses import dataclass

ROBOT = "sia20d"
NODE_ARGS = ("-p", "rng_seed:=1")             # the node as the issue starts it
NODE_PREFIX = "/pso_ik"                        # the node's default name, no namespace
CONTROLLER_ACTION = "/joint_trajectory_controller/follow_joint_trajectory"
SIDE = 0.25                                    # the paper's square [m]
LINE_POSES, LINE_LENGTH = 10, 0.05             # the first Path of a start [poses, m]
WARMUP_LINE = 0.02                             # part 2's uncounted lines, out and back [m]
SOLVE_TRY = 1.0            # [s] one try of the first solve_ik; unanswered, it is sent again
START_TIMEOUT = 300.0      # [s] a cold start must answer within this
STAGES_TIMEOUT = 180.0     # [s] ... and log its background stages ready within this after
PATH_TIMEOUT = 120.0       # [s] a PathStatus must arrive within this plus the motion's length
SETTLE = 0.2               # [s] after a PathStatus, before the final joint_states is read
DOMAIN_PROBE = 1.5         # [s] listening for other nodes on a candidate ROS_DOMAIN_ID
POLL = 0.005               # [s] how often the main thread looks at what arrived


@dataclass(frozen=True)
class Settings:
    """What one run does: start counts, square sizes [poses], repeats, the square's side [m]."""

    cold: int = 1
    warm: int = 3
    poses: tuple = (100, 2000)
    repeats: int = 8
    side: float = SIDE
