"""Render what ~/collision_markers holds, offline, to docs/figures/collision_markers.png: the
SDA20D at home with a table (a BOX) and a ball (a SPHERE) as world objects.

The objects go through the node's own conversion (pso_ik_ros.conversions.
collision_object_capsules, from CollisionObject messages) and the array through the node's own
marker function (pso_ik_ros.markers.collision_markers); this script only draws each marker as
RViz would: a CYLINDER from its pose and scale, a SPHERE of its diameter, in its colour.

    .venv/bin/python scripts/render_collision_markers.py [output.png]
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from geometry_msgs.msg import Pose
from shape_msgs.msg import SolidPrimitive
from visualization_msgs.msg import Marker

from pso_ik_interfaces.msg import CollisionObject
from pso_ik_ros.conversions import collision_object_capsules
from pso_ik_ros.core import flat_parameters, load_robot, matrix_from_quaternion
from pso_ik_ros.core.collision import WORLD, Element
from pso_ik_ros.core.collision_sources import collision_from_params
from pso_ik_ros.markers import collision_markers
from pso_ik_ros.world import object_element_name

ROOT = Path(__file__).resolve().parents[1]


def objects() -> list[CollisionObject]:
    """The two world objects, as a client would publish them on ~/collision_objects."""
    table = CollisionObject(id="table", operation=CollisionObject.ADD)
    table.header.frame_id = "base_link"
    table.primitives = [SolidPrimitive(type=SolidPrimitive.BOX, dimensions=[0.6, 1.2, 0.05])]
    ball = CollisionObject(id="ball", operation=CollisionObject.ADD)
    ball.primitives = [SolidPrimitive(type=SolidPrimitive.SPHERE, dimensions=[0.08])]
    poses = []
    for centre in ((0.85, -0.45, 0.8), (0.75, -0.35, 1.3)):
        pose = Pose()
        pose.position.x, pose.position.y, pose.position.z = centre
        pose.orientation.w = 1.0
        poses.append(pose)
    table.primitive_poses, ball.primitive_poses = [poses[0]], [poses[1]]
    return [table, ball]


def markers():
    """The MarkerArray the node publishes for the SDA20D at home with those objects."""
    robot = load_robot("sda20d")
    model = collision_from_params(robot, flat_parameters("sda20d"))
    elements = [Element(object_element_name(msg.id), WORLD,
                        tuple(collision_object_capsules(msg))) for msg in objects()]
    world = [(e.name, c) for e in elements for c in e.capsules]
    return collision_markers(model.world_capsules(robot.home), world, robot.base_frame)


def _surface(marker: Marker, resolution: int = 24):
    """x, y, z grids of one CYLINDER or SPHERE marker's surface, in the marker's frame."""
    p, o = marker.pose.position, marker.pose.orientation
    rotation = matrix_from_quaternion(np.array([o.w, o.x, o.y, o.z]))
    u = np.linspace(0.0, 2.0 * np.pi, resolution)
    if marker.type == Marker.SPHERE:
        v = np.linspace(0.0, np.pi, resolution // 2)
        r = 0.5 * marker.scale.x
        local = np.stack([r * np.outer(np.cos(u), np.sin(v)), r * np.outer(np.sin(u), np.sin(v)),
                          r * np.outer(np.ones_like(u), np.cos(v))], axis=-1)
    else:                                           # CYLINDER along its z axis
        h = np.array([-0.5, 0.5]) * marker.scale.z
        r = 0.5 * marker.scale.x
        local = np.stack([r * np.outer(np.cos(u), np.ones(2)), r * np.outer(np.sin(u),
                                                                              np.ones(2)),
                          np.outer(np.ones_like(u), h)], axis=-1)
    points = local @ rotation.T + np.array([p.x, p.y, p.z])
    return points[..., 0], points[..., 1], points[..., 2]


def render(array, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    figure = plt.figure(figsize=(13.0, 6.5))
    shown = [m for m in array.markers if m.action == Marker.ADD]
    points = np.array([[m.pose.position.x, m.pose.position.y, m.pose.position.z]
                       for m in shown])
    low, high = points.min(axis=0) - 0.25, points.max(axis=0) + 0.25
    centre, half = 0.5 * (low + high), 0.5 * float(np.max(high - low))
    bottom = max(0.0, centre[2] - half)
    # two views of the same markers: in perspective, and from above (matplotlib draws each
    # surface whole, without depth sorting, so one view alone can mislead)
    for index, (elevation, azimuth, title) in enumerate(((20, -120, "perspective"),
                                                         (90, -90, "from above (x right)"))):
        axes = figure.add_subplot(1, 2, index + 1, projection="3d")
        for marker in shown:
            c = marker.color
            axes.plot_surface(*_surface(marker), color=(c.r, c.g, c.b),
                              alpha=min(1.0, c.a + 0.2), linewidth=0, shade=True)
        axes.set_xlim(centre[0] - half, centre[0] + half)
        axes.set_ylim(centre[1] - half, centre[1] + half)
        axes.set_zlim(bottom, bottom + 2 * half)
        axes.set_box_aspect((1, 1, 1))
        axes.set_xlabel("x [m]")
        axes.set_ylabel("y [m]")
        if elevation < 90:
            axes.set_zlabel("z [m]")
        else:
            axes.set_zticks([])
        axes.view_init(elev=elevation, azim=azimuth)
        axes.set_title(title)
    counts = {ns: sum(m.ns == ns for m in shown) for ns in sorted({m.ns for m in shown})}
    legend = [Patch(color=(m.color.r, m.color.g, m.color.b),
                    label=f"{m.ns} ({counts[m.ns]} markers)")
              for m in {m.ns: m for m in shown}.values()]
    figure.legend(handles=legend, loc="lower center", ncol=2)
    figure.suptitle("~/collision_markers: the SDA20D at home, a table (BOX 0.6 x 1.2 x 0.05 m) "
                    "and a ball (SPHERE r 0.08 m);\neach capsule is a CYLINDER and two SPHERE "
                    "markers, in base_link")
    figure.tight_layout(rect=(0, 0.05, 1, 0.92))
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=100)
    plt.close(figure)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    path = Path(argv[0]) if argv else ROOT / "docs" / "figures" / "collision_markers.png"
    array = markers()
    render(array, path)
    print(f"{path}: {sum(m.action == Marker.ADD for m in array.markers)} markers")
    return 0


if __name__ == "__main__":
    sys.exit(main())
