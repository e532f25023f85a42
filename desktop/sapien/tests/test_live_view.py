"""The live view (``--viser``) and the trajectory message, on a real PickCube episode: a client
that speaks viser's own wire protocol (a websocket with subprotocol ``viser-v<version>``; each
binary frame: 8-byte msgpack length, 8-byte compressed length, zstd-compressed msgpack
``{"messages": [...]}``, then raw buffers) sees the robot links, the cube, the grasp and TCP
frames and the event labels, and poses that change between updates. A port in use is a
``notice``, not a dead worker."""

from __future__ import annotations

import socket
import threading
import time
import unittest

from gtpfa_sapien.episode import driver_defaults

# The centred top-down grasp of desktop/tests/rollout_pick_cube.rs (TCP z down, y along +y).
GRASP = {"object_from_grasp": {"p": [0.0, 0.0, 0.0], "q": [0.0, 0.0, 1.0, 0.0]}, "width": 0.06, "depth": 0.02}
NO_NOISE = {k: 0.0 for k in ("object_xy_sigma", "object_yaw_sigma", "grasp_pos_sigma", "grasp_rot_sigma", "action_noise")}


class ListChannel:
    def __init__(self):
        self.sent = []

    def send(self, msg):
        self.sent.append(msg)


def free_port() -> int:
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def request(config_overrides=None, trials=((0, 5),)):
    return {
        "v": 1,
        "type": "run",
        "task": "pick-cube",
        "grasp_index": 0,
        "grasp": GRASP,
        "trials": [{"trial": t, "seed": s} for t, s in trials],
        "config": {**driver_defaults(), **NO_NOISE, **(config_overrides or {})},
    }


class ViserClient:
    """Collects every scene message a viser server sends (in a thread)."""

    def __init__(self, port: int):
        import viser
        from websockets.sync.client import connect

        self.ws = connect(f"ws://127.0.0.1:{port}", subprotocols=[f"viser-v{viser.__version__}"], max_size=None)
        self.messages: list[dict] = []
        self.lock = threading.Lock()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        import msgspec.msgpack
        import zstandard

        try:
            while True:
                raw = self.ws.recv()
                n_inner = int.from_bytes(raw[0:8], "little")
                n_comp = int.from_bytes(raw[8:16], "little")
                inner = zstandard.ZstdDecompressor().decompress(raw[16 : 16 + n_comp], max_output_size=n_inner)
                batch = msgspec.msgpack.decode(inner)
                with self.lock:
                    self.messages.extend(batch["messages"])
        except Exception:  # noqa: BLE001  (closed)
            return

    def snapshot(self) -> list[dict]:
        with self.lock:
            return list(self.messages)

    def close(self):
        self.ws.close()


class LiveViewTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        from gtpfa_sapien.worker import Runner

        cls.port = free_port()
        cls.chan = ListChannel()
        cls.runner = Runner(cls.chan, viser=f"127.0.0.1:{cls.port}")
        t0 = time.monotonic()
        if cls.runner.live_view() is None:
            raise AssertionError(f"the live view did not start: {cls.chan.sent}")
        cls.client = ViserClient(cls.port)
        cls.runner.run_request(request({"trajectory_hz": 10.0}))
        time.sleep(1.0)  # the server sends in windows
        cls.messages = cls.client.snapshot()
        cls.seconds = time.monotonic() - t0

    @classmethod
    def tearDownClass(cls):
        cls.client.close()
        cls.runner.live.stop()

    def created(self) -> dict[str, dict]:
        return {m["name"]: m for m in self.messages if m.get("type", "").endswith("Message") and "props" in m and "name" in m}

    def test_scene_nodes_exist(self):
        names = set(self.created())
        for want in ("/robot/panda_link0", "/robot/panda_hand", "/robot/panda_leftfinger", "/objects/cube", "/grasp", "/tcp"):
            self.assertIn(want, names, f"no scene node {want}; nodes: {sorted(names)[:40]}")
        geometry = [n for n, m in self.created().items() if n.startswith("/robot/panda_link3/") and m["type"] in ("MeshMessage", "BoxMessage")]
        self.assertTrue(geometry, "the robot link has geometry below its frame")
        self.assertTrue(any(n.startswith("/objects/cube/") and m["type"] == "BoxMessage" for n, m in self.created().items()), "the cube is a box")
        labels = [m["props"]["text"] for m in self.created().values() if m["type"] == "LabelMessage" and m["name"].startswith("/events/")]
        self.assertTrue(any(t.startswith("grasped") for t in labels), f"event labels: {labels}")
        self.assertTrue(any("success" in t for t in labels), f"event labels: {labels}")

    def test_poses_change_between_updates(self):
        for node, moved in (("/objects/cube", 0.03), ("/tcp", 0.05), ("/robot/panda_hand", 0.05)):
            zs = [m["position"] for m in self.messages if m.get("type") == "SetPositionMessage" and m.get("name") == node]
            self.assertGreater(len(zs), 5, f"{node}: {len(zs)} position updates")
            spread = max(p[2] for p in zs) - min(p[2] for p in zs)
            self.assertGreater(spread, moved, f"{node}: z moved only {spread:.3f} m over {len(zs)} updates")

    def test_trajectory_message_comes_before_its_episode(self):
        kinds = [m["type"] for m in self.chan.sent]
        self.assertEqual(kinds[-3:], ["trajectory", "episode", "done"], kinds)
        traj = self.chan.sent[-3]["trajectory"]
        rec = self.chan.sent[-2]["record"]
        self.assertEqual((traj["grasp_index"], traj["trial"], traj["seed"]), (rec["grasp_index"], rec["trial"], rec["seed"]))
        steps = [f["step"] for f in traj["frames"]]
        self.assertEqual(steps[0], 0)
        self.assertEqual(steps[-1], rec["xi"]["steps"])
        self.assertEqual({b - a for a, b in zip(steps[:-2], steps[1:-1])}, {2}, "every 2nd control step at 20 Hz")
        self.assertAlmostEqual(traj["hz"], 10.0)
        self.assertTrue(rec["success_once"], rec["xi"])
        self.assertGreater(traj["frames"][-1]["object"]["p"][2], traj["frames"][0]["object"]["p"][2] + 0.02, "the cube was lifted")

    def test_a_port_in_use_is_a_notice(self):
        from gtpfa_sapien.worker import Runner

        chan = ListChannel()
        other = Runner(chan, viser=f"127.0.0.1:{self.port}")  # the first view holds the port
        self.assertIsNone(other.live_view())
        notices = [m["message"] for m in chan.sent if m["type"] == "notice"]
        self.assertEqual(len(notices), 1, chan.sent)
        self.assertIn(f"cannot listen on 127.0.0.1:{self.port}", notices[0])
        self.assertIn("without a live view", notices[0])


if __name__ == "__main__":
    unittest.main()
