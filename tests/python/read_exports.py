"""Reads `pipeline export` output the way BimanGrasp's and DexGraspBench's loaders do
(numpy only) and prints, as JSON, each grasp's palm poses back in dualgrasp's object frame.

usage: read_exports.py BIMANGRASP_DIR DEXGRASPBENCH_DIR CELL OBJECT

The rotations are rebuilt here from the documented conventions, independently of the Rust
code: BimanGrasp's WRJR are transforms3d's default static x-y-z Euler angles,
R = Rz(z) Ry(y) Rx(x) (their left palm frame is ours turned half a turn about z); DexGraspBench's dummy arm nests hinges about x, y, z, R = Rx Ry Rz,
and its palm sits 0.034 m along the last frame's z from base + (tx, ty, tz).
"""
import json
import os
import sys

import numpy as np


def rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def offset(out, obj):
    with open(os.path.join(out, "objects", obj, "dualgrasp_frame.json")) as f:
        return np.array(json.load(f)["offset"])


def bimangrasp(out, cell, obj):
    data = np.load(os.path.join(out, cell, obj + ".npy"), allow_pickle=True)
    assert isinstance(data, np.ndarray) and data.dtype == object and data.ndim == 1, (type(data), data.dtype)
    off = offset(out, obj)
    grasps = []
    for entry in data:
        hands = {}
        for side in ("left", "right"):
            q = entry["qpos_" + side]
            assert len([k for k in q if k.startswith("robot0:")]) == 22
            r = rz(q["WRJRz"]) @ ry(q["WRJRy"]) @ rx(q["WRJRx"])
            if side == "left":
                # Their left palm frame is dualgrasp's turned half a turn about z.
                r = r @ np.diag([-1.0, -1.0, 1.0])
            t = np.array([q["WRJTx"], q["WRJTy"], q["WRJTz"]]) + off
            hands[side] = {"rotation": r.tolist(), "translation": t.tolist()}
        hands["scale"] = float(entry["scale"])
        grasps.append(hands)
    return grasps


def dexgraspbench(out, cell, obj):
    folder = os.path.join(out, cell, obj)
    files = sorted(os.listdir(folder), key=lambda n: int(n.split(".")[0]))
    grasps = []
    for name in files:
        g = np.load(os.path.join(folder, name), allow_pickle=True).item()
        assert isinstance(g, dict)
        names = g["joint_names"]
        q = np.asarray(g["grasp_qpos"], dtype=np.float64)
        assert q.shape == (len(names),) == (56,)
        info = json.load(open(os.path.join(g["obj_path"], "info", "simplified.json")))
        assert info["mass"] > 0 and info["density"] > 0
        hands = {}
        for side, arm, base in (("left", "la_", 0.1), ("right", "ra_", -0.1)):
            v = {j: q[names.index(arm + j)] for j in ("TransXJ", "TransYJ", "TransZJ", "RotXJ", "RotYJ", "RotZJ")}
            r = rx(v["RotXJ"]) @ ry(v["RotYJ"]) @ rz(v["RotZJ"])
            p = np.array([0.0, base, 0.0]) + np.array([v["TransXJ"], v["TransYJ"], v["TransZJ"]]) + r @ np.array([0.0, 0.0, 0.034])
            hands[side] = {"rotation": r.tolist(), "translation": (p + offset(out, obj)).tolist()}
        hands["scale"] = float(g["obj_scale"])
        grasps.append(hands)
    return grasps


if __name__ == "__main__":
    b, d, cell, obj = sys.argv[1:5]
    print(json.dumps({"bimangrasp": bimangrasp(b, cell, obj), "dexgraspbench": dexgraspbench(d, cell, obj)}))
