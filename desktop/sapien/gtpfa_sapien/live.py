"""The live view: a worker publishes its SAPIEN scene to a viser server (``--viser HOST:PORT``).

Scene tree (viser node names):

- ``/robot/<link>`` (e.g. ``/robot/panda_hand``) and ``/objects/<actor>`` (e.g.
  ``/objects/cube``, ``/objects/table-workspace``): one frame per link / actor at its world pose,
  with its geometry below it (``.../g0``, ``.../g1``: boxes, spheres, capsules, meshes), added
  once per name (the scene is rebuilt at every reset; the names stay);
- ``/grasp``: the episode's (perturbed) grasp frame, ``/tcp``: ManiSkill Panda's TCP;
- ``/events/<n>``: a label per event (grasped, slip, drop, success, planner failure, abort) at
  the TCP where it happened; ``/episode``: a label with the task, grasp, trial and phase.

Poses are sent every :data:`PUBLISH_EVERY` control steps. The server is started by
:func:`start`, which never raises: a port in use or a missing ``viser`` is reported in words
(the worker sends it as a ``notice``) and the worker runs on without a view.
"""

from __future__ import annotations

import socket
import sys

import numpy as np

#: Control steps between pose updates.
PUBLISH_EVERY = 4
#: An entity whose render meshes have more vertices than this is drawn from its (convex)
#: collision shapes instead (the Panda's visual meshes have 20k-60k vertices per link).
MAX_RENDER_VERTICES = 20_000
#: Actors not drawn (the ground is a plane; a grid stands for it).
SKIPPED = ("ground",)

EVENT_COLOURS = {"grasped": (40, 160, 40), "success": (20, 120, 220)}


def parse_address(address: str) -> tuple[str, int]:
    host, _, port = address.strip().rpartition(":")
    host = host.strip("[]")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"--viser `{address}`: expected HOST:PORT, e.g. 127.0.0.1:8081")
    return host, int(port)


def port_free(host: str, port: int) -> str | None:
    """``None`` when ``host:port`` can be bound (as viser binds it), else why not."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    s = socket.socket(family, socket.SOCK_STREAM)
    try:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.bind((host, port))
        return None
    except OSError as e:
        return e.strerror or str(e)
    finally:
        s.close()


def start(address: str):
    """``(LiveView, None)`` with a server listening on ``address``, or ``(None, message)``."""
    try:
        host, port = parse_address(address)
    except ValueError as e:
        return None, str(e)
    why = port_free(host, port)
    if why is not None:
        return None, f"live view: cannot listen on {host}:{port} ({why}; is another viser or gtpfa rollout --viser running?); this worker runs without a live view"
    try:
        import viser
    except ImportError as e:
        return None, f"live view: viser is not installed ({e}); run desktop/sapien/install.sh; this worker runs without a live view"
    try:
        server = viser.ViserServer(host=host, port=port, verbose=False)
    except Exception as e:  # noqa: BLE001  (a view must never stop the rollouts)
        return None, f"live view: cannot start viser on {host}:{port}: {type(e).__name__}: {e}"
    if server.get_port() != port:
        # viser moves to the next free port when its port is taken (a race with the check above).
        got = server.get_port()
        server.stop()
        return None, f"live view: {host}:{port} was taken (viser offered port {got}); this worker runs without a live view"
    return LiveView(server), None


def _rgb(material, default=(170, 170, 170)):
    try:
        c = material.base_color
        return tuple(int(max(0.0, min(1.0, float(v))) * 255) for v in c[:3])
    except Exception:  # noqa: BLE001
        return default


def _pose_args(pose) -> dict:
    return {"position": tuple(float(v) for v in pose.p), "wxyz": tuple(float(v) for v in pose.q)}


class LiveView:
    """Publishes one worker's episodes; a hook of :class:`gtpfa_sapien.episode.Monitor`."""

    def __init__(self, server):
        self.server = server
        self.scene = server.scene
        self.known: set[str] = set()  # nodes whose geometry has been sent
        self.empty: set[str] = set()  # entities without geometry
        self.nodes: list[tuple[str, object]] = []  # (node name, SAPIEN entity) to update
        self.handles: dict[str, object] = {}
        self.events: list = []
        self.n_events = 0
        self.flags: dict[str, bool] = {}
        self.title = ""
        self.broken: str | None = None
        self.scene.add_grid("/ground", width=2.0, height=2.0, cell_size=0.1, position=(0.0, 0.0, 0.0))

    # -- geometry -----------------------------------------------------------------------
    def _add_render_shapes(self, name: str, shapes) -> int:
        import sapien

        n = 0
        for s in shapes:
            local = _pose_args(s.local_pose)
            g = f"{name}/g{n}"
            if isinstance(s, sapien.render.RenderShapeBox):
                self.scene.add_box(g, color=_rgb(s.material), dimensions=tuple(2 * float(v) for v in s.half_size), **local)
            elif isinstance(s, sapien.render.RenderShapeSphere):
                self.scene.add_icosphere(g, radius=float(s.radius), color=_rgb(s.material), subdivisions=2, **local)
            elif isinstance(s, sapien.render.RenderShapeCapsule):
                self._capsule(g, float(s.radius), float(s.half_length), _rgb(s.material), local)
            elif isinstance(s, sapien.render.RenderShapeCylinder):
                self._cylinder(g, float(s.radius), float(s.half_length), _rgb(s.material), local)
            elif isinstance(s, sapien.render.RenderShapeTriangleMesh):
                scale = np.asarray(s.scale, dtype=np.float32)
                for i, part in enumerate(s.parts):
                    v = np.asarray(part.get_vertices(), dtype=np.float32) * scale
                    f = np.asarray(part.get_triangles(), dtype=np.uint32)
                    if len(v) and len(f):
                        self.scene.add_mesh_simple(f"{g}_{i}", v, f, color=_rgb(part.material), **local)
            else:
                continue
            n += 1
        return n

    def _add_collision_shapes(self, name: str, shapes) -> int:
        import sapien

        grey = (200, 200, 205)
        n = 0
        for s in shapes:
            local = _pose_args(s.local_pose)
            g = f"{name}/g{n}"
            if isinstance(s, sapien.physx.PhysxCollisionShapeBox):
                self.scene.add_box(g, color=grey, dimensions=tuple(2 * float(v) for v in s.half_size), **local)
            elif isinstance(s, sapien.physx.PhysxCollisionShapeSphere):
                self.scene.add_icosphere(g, radius=float(s.radius), color=grey, subdivisions=2, **local)
            elif isinstance(s, sapien.physx.PhysxCollisionShapeCapsule):
                self._capsule(g, float(s.radius), float(s.half_length), grey, local)
            elif isinstance(s, sapien.physx.PhysxCollisionShapeCylinder):
                self._cylinder(g, float(s.radius), float(s.half_length), grey, local)
            elif isinstance(s, (sapien.physx.PhysxCollisionShapeConvexMesh, sapien.physx.PhysxCollisionShapeTriangleMesh)):
                v = np.asarray(s.get_vertices(), dtype=np.float32) * np.asarray(s.scale, dtype=np.float32)
                f = np.asarray(s.get_triangles(), dtype=np.uint32)
                if not (len(v) and len(f)):
                    continue
                self.scene.add_mesh_simple(g, v, f, color=grey, **local)
            else:
                continue
            n += 1
        return n

    def _capsule(self, g, radius, half_length, colour, local):
        import trimesh

        # SAPIEN's capsules lie along x; trimesh's along z.
        m = trimesh.creation.capsule(height=2 * half_length, radius=radius)
        m.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
        self.scene.add_mesh_simple(g, m.vertices.astype(np.float32), m.faces.astype(np.uint32), color=colour, **local)

    def _cylinder(self, g, radius, half_length, colour, local):
        import trimesh

        m = trimesh.creation.cylinder(radius=radius, height=2 * half_length)
        m.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
        self.scene.add_mesh_simple(g, m.vertices.astype(np.float32), m.faces.astype(np.uint32), color=colour, **local)

    def _add_entity(self, name: str, entity) -> bool:
        import sapien

        render = entity.find_component_by_type(sapien.render.RenderBodyComponent)
        shapes = list(render.render_shapes) if render is not None else []
        n_vertices = sum(
            sum(len(p.get_vertices()) for p in s.parts) for s in shapes if isinstance(s, sapien.render.RenderShapeTriangleMesh)
        )
        self.handles[name] = self.scene.add_frame(name, show_axes=False, **_pose_args(entity.pose))
        if shapes and n_vertices <= MAX_RENDER_VERTICES and self._add_render_shapes(name, shapes):
            return True
        bodies = [c for c in entity.components if isinstance(c, sapien.physx.PhysxRigidBaseComponent)]
        return sum(self._add_collision_shapes(name, b.collision_shapes) for b in bodies) > 0

    def _scan(self, u):
        """The entities of the (rebuilt) scene: robot links under ``/robot``, actors under
        ``/objects``; geometry sent for names not seen before."""
        robot = {link._objs[0].entity.name for link in u.agent.robot.links}
        prefix = "scene-0_"
        self.nodes = []
        for e in u.scene.sub_scenes[0].entities:
            short = e.name[len(prefix):] if e.name.startswith(prefix) else e.name
            if short in SKIPPED:
                continue
            name = f"/robot/{short}" if e.name in robot else f"/objects/{short}"
            if name in self.empty:
                continue
            if name not in self.known:
                if not self._add_entity(name, e):  # nothing to draw (a camera, a light, a TCP link)
                    self.handles.pop(name).remove()
                    self.empty.add(name)
                    continue
                self.known.add(name)
            self.nodes.append((name, e))

    # -- the hook interface of Monitor --------------------------------------------------------
    def begin(self, title: str):
        self.title = title

    def start(self, mon, world_from_grasp):
        self._guard(self._start, mon, world_from_grasp)

    def _start(self, mon, world_from_grasp):
        with self.server.atomic():
            for h in self.events:
                h.remove()
            self.events, self.flags = [], {}
            self._scan(mon.u)
            self.scene.add_frame("/grasp", axes_length=0.05, axes_radius=0.003, origin_radius=0.006, **_pose_args(world_from_grasp))
            self.handles["/tcp"] = self.scene.add_frame("/tcp", axes_length=0.04, axes_radius=0.002, origin_radius=0.005, **_pose_args(mon.tcp()))
            self.handles["/episode"] = self.scene.add_label("/episode", self.title, position=(0.0, -0.4, 0.5))
            self._update(mon)

    def step(self, mon):
        if mon.steps % PUBLISH_EVERY == 0:
            self._guard(self._step, mon)

    def _step(self, mon):
        with self.server.atomic():
            self._update(mon)
            for flag, text in (("grasped", "grasped"), ("slipped", "slip"), ("dropped", "drop"), ("success_once", "success")):
                if getattr(mon, flag) and not self.flags.get(flag):
                    self.flags[flag] = True
                    self.event(mon, f"{text} (step {mon.steps})")

    def finish(self, mon, outcome=None):
        self._guard(self._finish, mon, outcome or {})

    def _finish(self, mon, outcome):
        self._step(mon)
        if outcome.get("planner_failed"):
            self.event(mon, f"planner failure ({outcome.get('failed_phase')})")
        elif outcome.get("abort"):
            self.event(mon, f"abort: {outcome['abort']}")
        end = "success at end" if mon.success_now else "no success at end"
        self.event(mon, f"{end} (step {mon.steps})")
        self.server.flush()

    def event(self, mon, text: str):
        self.n_events += 1
        p = mon.tcp().p
        h = self.scene.add_label(f"/events/{self.n_events}", text, position=(float(p[0]), float(p[1]), float(p[2]) + 0.03 * (1 + len(self.events) % 4)))
        self.events.append(h)

    def _update(self, mon):
        for name, e in self.nodes:
            h = self.handles[name]
            pose = e.pose
            h.position = tuple(float(v) for v in pose.p)
            h.wxyz = tuple(float(v) for v in pose.q)
        tcp = mon.tcp()
        self.handles["/tcp"].position = tuple(float(v) for v in tcp.p)
        self.handles["/tcp"].wxyz = tuple(float(v) for v in tcp.q)
        self.handles["/episode"].text = f"{self.title} | {mon.phase} | step {mon.steps}"

    def _guard(self, fn, *args):
        if self.broken is not None:
            return
        try:
            fn(*args)
        except Exception as e:  # noqa: BLE001  (the view must never stop an episode)
            import traceback

            traceback.print_exc(file=sys.stderr)
            self.broken = f"live view stopped: {type(e).__name__}: {e}"

    def stop(self):
        try:
            self.server.stop()
        except Exception:  # noqa: BLE001
            pass
