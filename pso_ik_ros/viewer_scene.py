"""The browser viewer's scene (:mod:`.viewer`), without ROS: a URDF's links at a configuration
(yourdfpy), drawn in a viser scene as one flat frame per link holding its visual meshes, and the
visualization_msgs markers of the pso_ik node (``~/path_markers``, ``~/collision_markers``)
turned into viser shapes.

Every pose is in the robot's base frame (the scene's world), metres; joint values in rad.
Scene names: ``/<root>/<link>`` per link (its pose: the link frame's, the FK of the
configuration shown), ``/<root>/<link>/visual_<k>`` its meshes (fixed in the link frame);
``/markers/<ns>/<id>`` per marker.
"""
from __future__ import annotations

import io
import os
from typing import Callable, Mapping

import numpy as np

# marker types of visualization_msgs/Marker (its constants, without importing ROS here)
CUBE, SPHERE, CYLINDER, LINE_STRIP, LINE_LIST, SPHERE_LIST = 1, 2, 3, 4, 5, 7
ADD, DELETE, DELETEALL = 0, 2, 3
LINE_WIDTH_MIN = 0.002        # thinnest line drawn [m] (a marker's scale.x below it is widened)


def wxyz_from_matrix(matrix: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix (3, 3) (or the rotation of a (4, 4))."""
    return wxyz_from_matrices(np.asarray(matrix, dtype=float)[None])[0]


def wxyz_from_matrices(matrices: np.ndarray) -> np.ndarray:
    """Unit quaternions (n, 4) (w, x, y, z; w >= 0) of rotations (n, 3, 3) or (n, 4, 4), in one
    numpy pass (Shepperd: from the largest of w, x, y, z, so never dividing by a small one)."""
    r = np.asarray(matrices, dtype=float)[:, :3, :3]
    trace = np.einsum("nii->n", r)
    # 4 * squares of w, x, y, z
    squares = np.stack([1.0 + trace, 1.0 + 2.0 * r[:, 0, 0] - trace,
                        1.0 + 2.0 * r[:, 1, 1] - trace, 1.0 + 2.0 * r[:, 2, 2] - trace], axis=1)
    largest = np.argmax(squares, axis=1)
    big = 0.5 * np.sqrt(np.maximum(squares[np.arange(len(r)), largest], 0.0))   # |that one|
    d = 0.25 / big
    zyx = (r[:, 2, 1] - r[:, 1, 2], r[:, 0, 2] - r[:, 2, 0], r[:, 1, 0] - r[:, 0, 1])
    xy, xz, yz = r[:, 0, 1] + r[:, 1, 0], r[:, 0, 2] + r[:, 2, 0], r[:, 1, 2] + r[:, 2, 1]
    q = np.empty((len(r), 4))
    for k, row in enumerate((
            (big, zyx[0] * d, zyx[1] * d, zyx[2] * d),
            (zyx[0] * d, big, xy * d, xz * d),
            (zyx[1] * d, xy * d, big, yz * d),
            (zyx[2] * d, xz * d, yz * d, big))):
        chosen = largest == k
        q[chosen] = np.stack(row, axis=1)[chosen]
    q *= np.where(q[:, :1] < 0.0, -1.0, 1.0)
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def matrix_from_wxyz(wxyz, position=(0.0, 0.0, 0.0)) -> np.ndarray:
    """The (4, 4) transform of a unit quaternion (w, x, y, z) and a position [m]."""
    import viser.transforms as vtf

    matrix = np.eye(4)
    matrix[:3, :3] = vtf.SO3(np.asarray(wxyz, dtype=float)).as_matrix()
    matrix[:3, 3] = position
    return matrix


def mesh_filename_handler(resolve_package: Callable[[str], str]) -> Callable[[str], str]:
    """A yourdfpy filename handler: ``package://pkg/rest`` -> ``resolve_package(pkg)/rest``
    (e.g. the ament index's share directory), ``file://path`` -> path, anything else as it is.
    A package that cannot be found leaves the name as it was (the mesh is then missing)."""

    def handler(name: str) -> str:
        if name.startswith("package://"):
            package, _, rest = name[len("package://"):].partition("/")
            try:
                return os.path.join(resolve_package(package), rest)
            except Exception:  # noqa: BLE001 - any lookup failure: the mesh is missing
                return name
        if name.startswith("file://"):
            return name[len("file://"):]
        return name

    return handler


class UrdfModel:
    """A URDF's kinematics and visual geometry (yourdfpy): link poses at a configuration.

    ``urdf``: the URDF text; ``filename_handler``: mesh name -> file path
    (:func:`mesh_filename_handler`). ValueError naming what is wrong when the text is not a
    URDF yourdfpy can read. :attr:`visuals` counts the URDF's <visual> elements,
    :attr:`geometry` holds those that loaded: (link, (4, 4) pose in the link frame, trimesh)."""

    def __init__(self, urdf: str, filename_handler: Callable[[str], str] | None = None):
        import yourdfpy

        if not isinstance(urdf, str) or "<robot" not in urdf:
            raise ValueError("robot_description: not a URDF document (no <robot> element)")
        try:
            self._urdf = yourdfpy.URDF.load(
                io.StringIO(urdf), build_scene_graph=True, load_meshes=True,
                build_collision_scene_graph=False, load_collision_meshes=False,
                filename_handler=filename_handler or (lambda name: name))
        except Exception as exc:  # noqa: BLE001 - lxml and yourdfpy raise many types
            raise ValueError(f"robot_description: yourdfpy cannot read it: {exc}") from exc
        urdf_model = self._urdf
        self.name = urdf_model.robot.name
        self.base_link = urdf_model.base_link
        self.joint_names = list(urdf_model.actuated_joint_names)
        self.links = list(urdf_model.link_map)
        parents = {joint.parent for joint in urdf_model.robot.joints}
        # links no joint leaves (the tool frames), in URDF order
        self.tips = [link for link in self.links if link not in parents] or self.links[-1:]
        self.visuals = sum(len(link.visuals) for link in urdf_model.robot.links)
        self.geometry: list[tuple[str, np.ndarray, object]] = []
        scene = urdf_model.scene
        if scene is not None:
            parents = scene.graph.transforms.parents
            for name, mesh in scene.geometry.items():
                link = parents[name]
                self.geometry.append((link, np.asarray(urdf_model.get_transform(name, link)),
                                      mesh))
        self._q = np.zeros(len(self.joint_names))

    def configuration(self, positions: Mapping[str, float]) -> np.ndarray:
        """Joint values in :attr:`joint_names` order from a name -> value map [rad]; a joint not
        in it keeps the value it had (0 at first)."""
        q = self._q.copy()
        for i, name in enumerate(self.joint_names):
            if name in positions:
                q[i] = float(positions[name])
        return q

    def link_poses(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """Every link's pose (4, 4) in the base link's frame at ``q`` (:attr:`joint_names`
        order) [m]."""
        q = np.asarray(q, dtype=float)
        if q.shape != (len(self.joint_names),) or not np.all(np.isfinite(q)):
            raise ValueError(f"q must be {len(self.joint_names)} finite joint values, got {q}")
        self._q = q.copy()
        self._urdf.update_cfg(q)
        return {link: np.asarray(self._urdf.get_transform(link, self.base_link))
                for link in self.links}


class RobotDisplay:
    """One robot drawn in a viser scene: a frame per link at ``/<root>/<link>``, its visual
    meshes as children. ``color`` (r, g, b) in [0, 1] and ``opacity`` override the URDF's
    materials (a ghost); None keeps them. :attr:`frames` maps link -> frame handle (its
    ``position`` [m] and ``wxyz`` are the link's pose shown); :attr:`q` the configuration
    shown (None before the first)."""

    def __init__(self, server, model: UrdfModel, root: str, color=None, opacity=None):
        self.model, self.root = model, root
        self.frames = {link: server.scene.add_frame(f"/{root}/{link}", show_axes=False)
                       for link in model.links}
        self.meshes = []
        for k, (link, pose, mesh) in enumerate(model.geometry):
            mesh = mesh.copy()
            mesh.apply_transform(pose)
            name = f"/{root}/{link}/visual_{k}"
            if color is None:
                self.meshes.append(server.scene.add_mesh_trimesh(name, mesh))
            else:
                self.meshes.append(server.scene.add_mesh_simple(
                    name, np.asarray(mesh.vertices), np.asarray(mesh.faces),
                    color=tuple(color), opacity=opacity))
        self.q: np.ndarray | None = None
        self._shown: dict[str, np.ndarray] = {}      # link -> the pose (4, 4) last sent

    def show(self, q: np.ndarray) -> None:
        """Put every link at its pose for ``q`` [rad]; only the links whose pose changed are
        sent to the page."""
        poses = self.model.link_poses(q)
        moved = [link for link, pose in poses.items()
                 if link not in self._shown or not np.array_equal(self._shown[link], pose)]
        if moved:
            wxyz = wxyz_from_matrices(np.stack([poses[link] for link in moved]))
            for link, quaternion in zip(moved, wxyz):
                frame = self.frames[link]
                frame.position = poses[link][:3, 3]
                frame.wxyz = quaternion
                self._shown[link] = poses[link]
        self.q = np.array(q, dtype=float)

    @property
    def visible(self) -> bool:
        return all(frame.visible for frame in self.frames.values())

    @visible.setter
    def visible(self, value: bool) -> None:
        for frame in self.frames.values():
            frame.visible = bool(value)

    def remove(self) -> None:
        for handle in list(self.meshes) + list(self.frames.values()):
            handle.remove()
        self.meshes, self.frames = [], {}


def _rgb(color) -> tuple[int, int, int]:
    return tuple(int(round(255 * min(max(float(c), 0.0), 1.0))) for c in
                 (color.r, color.g, color.b))


def _pose(marker) -> tuple[np.ndarray, np.ndarray]:
    """(position (3,), wxyz (4,)) of a marker's pose, checked finite and unit."""
    p, o = marker.pose.position, marker.pose.orientation
    position = np.array([p.x, p.y, p.z], dtype=float)
    wxyz = np.array([o.w, o.x, o.y, o.z], dtype=float)
    norm = float(np.linalg.norm(wxyz))
    if not (np.all(np.isfinite(position)) and np.isfinite(norm)) or norm < 1e-6:
        raise ValueError(f"marker {marker.ns}/{marker.id}: pose is not finite or its "
                         f"quaternion is zero")
    return position, wxyz / norm


def _points(marker) -> np.ndarray:
    points = np.array([[p.x, p.y, p.z] for p in marker.points], dtype=float).reshape(-1, 3)
    if not np.all(np.isfinite(points)):
        raise ValueError(f"marker {marker.ns}/{marker.id}: a point is not finite")
    return points


class MarkerLayer:
    """visualization_msgs/MarkerArray contents drawn in a viser scene under ``/markers``: CUBE,
    SPHERE and CYLINDER as shapes at their pose, LINE_LIST and LINE_STRIP as line segments,
    SPHERE_LIST as spheres; DELETEALL clears its namespace (all when empty), DELETE its marker.
    A marker that cannot be drawn (a non-finite pose, an unknown type, a bad scale) is left
    out and named in :meth:`apply`'s returned problems; the others are drawn.
    :attr:`handles` maps (ns, id) -> (the marker's kind and size, viser handle)."""

    def __init__(self, server, root: str = "markers"):
        self._server, self._root = server, root
        self.handles: dict[tuple[str, int], tuple[tuple, object]] = {}

    def apply(self, markers) -> list[str]:
        """Draw one MarkerArray's markers; returns the problems (one text per bad marker).

        A DELETEALL followed by the same markers again (the node's ~/collision_markers, 5 times
        a second while the arm moves) moves the shapes already drawn instead of removing and
        re-adding them: what a DELETEALL covers is removed at the end of the array unless an
        ADD of the same (ns, id) came after it."""
        problems, doomed = [], set()
        for marker in markers:
            key = (marker.ns, int(marker.id))
            if marker.action == DELETEALL:
                doomed |= {k for k in self.handles if not marker.ns or k[0] == marker.ns}
                continue
            try:
                self._apply_one(marker)
            except (ValueError, TypeError) as exc:
                problems.append(str(exc))
            else:
                doomed.discard(key)
        self._remove(lambda k: k in doomed)
        return problems

    def _remove(self, predicate) -> None:
        for key in [key for key in self.handles if predicate(key)]:
            self.handles.pop(key)[1].remove()

    def _apply_one(self, marker) -> None:
        key = (marker.ns, int(marker.id))
        if marker.action == DELETE:
            self._remove(lambda k: k == key)
            return
        if marker.action != ADD:
            raise ValueError(f"marker {marker.ns}/{marker.id}: action {marker.action} is not "
                             f"ADD, DELETE or DELETEALL")
        scale = np.array([marker.scale.x, marker.scale.y, marker.scale.z], dtype=float)
        if not np.all(np.isfinite(scale)) or np.any(scale < 0):
            raise ValueError(f"marker {marker.ns}/{marker.id}: scale {scale.tolist()} is not "
                             f"finite and >= 0")
        color = _rgb(marker.color)
        opacity = float(marker.color.a) if np.isfinite(marker.color.a) else 1.0
        position, wxyz = _pose(marker)
        shape = (marker.type, tuple(np.round(scale, 9)), color, round(opacity, 3))
        old = self.handles.get(key)
        if old is not None and old[0] == shape and marker.type in (CUBE, SPHERE, CYLINDER):
            old[1].position, old[1].wxyz = position, wxyz        # the same shape moved
            return
        name = f"/{self._root}/{marker.ns or '_'}/{marker.id}"
        scene = self._server.scene
        translucent = opacity if opacity < 1.0 else None
        if marker.type == CUBE:
            handle = scene.add_box(name, color=color, dimensions=tuple(scale),
                                   opacity=translucent, position=position, wxyz=wxyz)
        elif marker.type == SPHERE:
            handle = scene.add_icosphere(name, radius=0.5 * float(scale[0]), color=color,
                                         opacity=translucent, position=position, wxyz=wxyz,
                                         subdivisions=2)
        elif marker.type == CYLINDER:
            handle = scene.add_cylinder(name, radius=0.5 * float(scale[0]),
                                        height=float(scale[2]), color=color,
                                        opacity=translucent, position=position, wxyz=wxyz,
                                        radial_segments=20)
        elif marker.type in (LINE_LIST, LINE_STRIP):
            points = _points(marker)
            if marker.type == LINE_STRIP:
                segments = np.stack([points[:-1], points[1:]], axis=1)
            else:
                if len(points) % 2:
                    raise ValueError(f"marker {marker.ns}/{marker.id}: a LINE_LIST needs an "
                                     f"even number of points, got {len(points)}")
                segments = points.reshape(-1, 2, 3)
            if len(marker.colors) == len(points) and len(points):
                per_point = np.array([_rgb(c) for c in marker.colors], dtype=np.uint8)
                colors = (per_point.reshape(-1, 2, 3) if marker.type == LINE_LIST
                          else np.stack([per_point[:-1], per_point[1:]], axis=1))
            else:
                colors = color
            handle = scene.add_line_segments(
                name, segments, colors, thickness=max(float(scale[0]), LINE_WIDTH_MIN),
                position=position, wxyz=wxyz)
        elif marker.type == SPHERE_LIST:
            points = _points(marker)
            handle = scene.add_point_cloud(name, points, colors=color,
                                           point_size=float(scale[0]), point_shape="circle",
                                           position=position, wxyz=wxyz)
        else:
            raise ValueError(f"marker {marker.ns}/{marker.id}: type {marker.type} is not drawn")
        # a node added under an existing name replaces it in viser's scene
        self.handles[key] = (shape, handle)
