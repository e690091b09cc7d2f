"""The world objects of ``~/collision_objects`` (pso_ik_interfaces/CollisionObject): ADD (or
replace) and REMOVE by id, each object one collision element of capsules in the robot's base
frame, kept in the order added. A message that cannot be used is refused whole, with an error
naming the field, and changes nothing.
"""
from __future__ import annotations

from pso_ik_interfaces.msg import CollisionObject

from .conversions import collision_object_capsules, primitive_counts
from .core.collision import WORLD, CollisionModel, Element
from .markers import collision_markers


def object_element_name(object_id: str) -> str:
    """The collision element of a world object: what refusals and Path reasons name."""
    return f"object '{object_id}'"


class World:
    """The world objects by id, and the robot's collision model with them."""

    def __init__(self, collision: CollisionModel | None, base_frame: str, log):
        self.collision = collision               # the robot's own model, None: no geometry
        self._base_frame = base_frame
        self._log = log
        self._objects: dict[str, Element] = {}

    def apply(self, msg: CollisionObject, quaternion_norm_tolerance: float) -> bool:
        """ADD, replace or REMOVE as ``msg`` says, logging what it did or why not; True when
        the objects changed."""
        log = self._log
        label = f"collision object '{msg.id}'"
        if msg.operation == CollisionObject.REMOVE:
            if not msg.id:
                count = len(self._objects)
                self._objects.clear()
                log.info(f"collision objects: all {count} removed (REMOVE with an empty id); "
                         f"0 objects in the world")
            elif msg.id not in self._objects:
                log.warning(f"{label}: REMOVE of an unknown id, nothing removed; objects in the "
                            f"world: {', '.join(map(repr, self._objects)) or 'none'}")
                return False
            else:
                del self._objects[msg.id]
                log.info(f"{label} removed; {self.count()} in the world")
        elif msg.operation == CollisionObject.ADD:
            problem = None
            frame = msg.header.frame_id
            if not msg.id:
                problem = "ADD needs a non-empty id"
            elif frame not in ("", self._base_frame):
                problem = (f"header.frame_id '{frame}' is not the robot's base frame "
                           f"'{self._base_frame}' (no TF lookup here)")
            else:
                try:
                    capsules = collision_object_capsules(msg, quaternion_norm_tolerance)
                except ValueError as exc:
                    problem = str(exc)
            if problem is not None:
                log.error(f"{label} refused: {problem}; the world is unchanged "
                          f"({self.count()})")
                return False
            replaced = msg.id in self._objects
            self._objects.pop(msg.id, None)          # a replaced object goes to the end
            self._objects[msg.id] = Element(object_element_name(msg.id), WORLD,
                                            tuple(capsules))
            log.info(f"{label} {'replaced' if replaced else 'added'}: {primitive_counts(msg)}, "
                     f"as {len(capsules)} capsule{'s' * (len(capsules) > 1)}; "
                     f"{self.count()} in the world"
                     + ("" if self.collision is not None else
                        "; the robot has no collision model: nothing is checked against it"))
        else:
            log.error(f"{label} refused: operation = {msg.operation} is not ADD (0) or REMOVE "
                      f"(1); the world is unchanged ({self.count()})")
            return False
        return True

    def count(self) -> str:
        """'n objects' in the world."""
        count = len(self._objects)
        return f"{count} object{'s' * (count != 1)}"

    def model(self) -> CollisionModel | None:
        """The robot's collision model with the current objects (None: the robot has none)."""
        return (None if self.collision is None
                else self.collision.with_obstacles(self._objects.values()))

    def markers(self, q, stamp):
        """~/collision_markers (MarkerArray): the robot's capsules at q (n,) [rad] and the
        world objects, in the base frame, stamped ``stamp``."""
        robot = [] if self.collision is None else self.collision.world_capsules(q)
        objects = [(e.name, c) for e in self._objects.values() for c in e.capsules]
        return collision_markers(robot, objects, self._base_frame, stamp)
