"""What the stress benches share: the robot, the node's name, the node parameters the checks
depend on (:class:`NodeSettings`) and the tolerances of the checks."""
from __future__ import annotations

from dataclasses import dataclass

from ...core.tolerances import Tolerances


ROBOT = "sia20d"
NODE_NAME = "pso_ik_stress"
DEFAULT_DOMAIN_ID = 77
REFUSED = "refused"
INTERNAL = "internal error"
# Equality of the node's reported errors with ours (same float64 joints, same FK and errors).
POSITION_EQUAL = 1e-9      # m
ANGLE_EQUAL = 1e-7         # rad
LIMIT_SLACK = 1e-9         # rad: the node's own slack on the joint limits


@dataclass(frozen=True)
class NodeSettings:
    """The node parameters the checks depend on, passed to the node explicitly, plus extras."""

    position_tolerance: float = 1e-4        # m
    orientation_tolerance: float = 1e-3     # rad
    quaternion_norm_tolerance: float = 0.05
    max_path_poses: int = 2000
    rng_seed: int = 0
    extra: tuple[str, ...] = ()             # further "name:=value" parameters (solver settings)

    @property
    def tolerances(self) -> Tolerances:
        """The node's solution test, as its solver holds it."""
        return Tolerances(self.position_tolerance, self.orientation_tolerance)

    def parameters(self) -> list[str]:
        """``-p name:=value`` arguments for the node."""
        params = [f"position_tolerance:={self.position_tolerance!r}",
                  f"orientation_tolerance:={self.orientation_tolerance!r}",
                  f"quaternion_norm_tolerance:={self.quaternion_norm_tolerance!r}",
                  f"max_path_poses:={self.max_path_poses}", f"rng_seed:={self.rng_seed}",
                  *self.extra]
        return [arg for p in params for arg in ("-p", p)]

    def ros_args(self, name: str = NODE_NAME) -> list[str]:
        return ["-r", f"__node:={name}", *self.parameters()]


# Cheaper solver for the 10 000-request fuzz run: one swarm of 30 generations (plus the local
# solver) instead of up to ten of 100; short Paths so that "too long" is cheap to send.
FUZZ_SETTINGS = NodeSettings(max_path_poses=50,
                             extra=("pso.restarts:=0", "pso.max_generations:=30"))
LOAD_SETTINGS = NodeSettings()       # the node as shipped (default preset)
MEMORY_SETTINGS = NodeSettings()


def stress_robot():
    """The robot every stress run drives (:data:`ROBOT`), loaded for the runs' own checks."""
    from ...core import load_robot
    return load_robot(ROBOT)
