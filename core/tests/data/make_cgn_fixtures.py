#!/usr/bin/env python3
"""Writes the Contact-GraspNet-style .npz fixtures of gtpfa's reader tests (numpy only).

The poses are built by hand in Contact-GraspNet's gripper frame (x closing, z approach, origin
0.1034 m behind the pad line) around pad-line centres chosen here, so the tests can check the
conversion against these centres. cgn_predictions.npz is saved as its inference.py saves results
(np.savez of dicts keyed by numpy-integer segment ids; the one-grasp segment's contact points
squeezed to (3,)); cgn_scene_compressed.npz has the whole-scene key -1, gripper_openings and
deflate; cgn_flat.npz holds plain arrays with segment_ids.

    .venv-peer/bin/python core/tests/data/make_cgn_fixtures.py   (run in core/tests/data)
"""
import numpy as np

B = 0.1034


def pose(x, z, centre):
    x = np.asarray(x, float)
    z = np.asarray(z, float)
    t = np.eye(4)
    t[:3, 0], t[:3, 1], t[:3, 2] = x, np.cross(z, x), z
    t[:3, 3] = np.asarray(centre) - B * z
    return t


def contacts(gs, ws):
    return np.array([g[:3, 3] + B * g[:3, 2] - w / 2 * g[:3, 0] for g, w in zip(gs, ws)])


s = np.sqrt(0.5)
g1 = [pose([1, 0, 0], [0, 0, -1], [0.1, 0.2, 0.3966]), pose([0, 1, 0], [1, 0, 0], [-0.0966, 0.0, 0.1])]
w1 = [0.03, 0.1]
g4 = [pose([s, s, 0], [0, 0, -1], [0.0, 0.0, 0.2966])]
w4 = [0.05]
seg = np.unique(np.array([0, 1, 4], dtype=np.uint8))[1:]
np.savez(
    "cgn_predictions.npz",
    pred_grasps_cam={seg[0]: np.array(g1, np.float32), seg[1]: np.array(g4, np.float32)},
    scores={seg[0]: np.array([0.9, 0.4], np.float32), seg[1]: np.array([0.7], np.float32)},
    contact_pts={seg[0]: contacts(g1, w1).astype(np.float32), seg[1]: contacts(g4, w4).astype(np.float32).squeeze()},
)
np.savez_compressed(
    "cgn_scene_compressed.npz",
    pred_grasps_cam={-1: np.array(g1, np.float32)},
    scores={-1: np.array([0.9, 0.4], np.float32)},
    gripper_openings={-1: np.array([0.045, 0.06], np.float32)},
)
np.savez(
    "cgn_flat.npz",
    pred_grasps_cam=np.array(g1 + g4),
    scores=np.array([0.9, 0.4, 0.7]),
    contact_pts=np.concatenate([contacts(g1, w1), contacts(g4, w4)]),
    segment_ids=np.array([1, 1, 4]),
)
