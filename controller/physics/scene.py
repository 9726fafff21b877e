"""The hand posed by joint angles, in MuJoCo (forward kinematics only): geoms with their world poses.

`view` and `render --video` pose the exported model (docs/physics.md) at each frame's joint angles
and draw its geoms: capsules for the phalanges, a box for the palm, the objects.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from controller.extras import missing_extra
from controller.names import mjcf_name
from controller.physics.mjcf import HandDesc, ObjectDesc, build_mjcf

DEG = np.pi / 180.0


def import_mujoco(what: str, extra: str) -> Any:
    try:
        import mujoco
    except ImportError:
        raise missing_extra(what, "mujoco", extra) from None
    return mujoco


@dataclass(frozen=True)
class Geom:
    name: str
    kind: str                              # "capsule" | "box" | "cylinder" | "sphere"
    size: tuple[float, ...]                # capsule (radius, half length), box half sizes, ...
    rgba: tuple[float, float, float, float]


class HandScene:
    """A kinematic MuJoCo model of the hand; `pose(theta_deg)` -> world pose of every drawn geom."""

    def __init__(self, desc: HandDesc, channels: Sequence[str], objects: Sequence[ObjectDesc] = (),
                 what: str = "the 3D view", extra: str = "view") -> None:
        mj = import_mujoco(what, extra)
        self.mj = mj
        self.model = mj.MjModel.from_xml_string(build_mjcf(desc, objects))
        self.data = mj.MjData(self.model)
        m = self.model
        self.channels = tuple(channels)
        self._qadr = [int(m.jnt_qposadr[mj.mj_name2id(m, mj.mjtObj.mjOBJ_JOINT, mjcf_name(c))]) for c in channels]
        kinds = {int(mj.mjtGeom.mjGEOM_CAPSULE): "capsule", int(mj.mjtGeom.mjGEOM_BOX): "box",
                 int(mj.mjtGeom.mjGEOM_CYLINDER): "cylinder", int(mj.mjtGeom.mjGEOM_SPHERE): "sphere"}
        self.geom_ids: list[int] = []
        self.geoms: list[Geom] = []
        for g in range(m.ngeom):
            name = mj.mj_id2name(m, mj.mjtObj.mjOBJ_GEOM, g) or f"geom{g}"
            kind = kinds.get(int(m.geom_type[g]))
            if kind is None or name.endswith("_collision"):
                continue                    # draw the visual geoms and the objects
            size = {"capsule": 2, "box": 3, "cylinder": 2, "sphere": 1}[kind]
            self.geom_ids.append(g)
            r, gr, b, a = (float(x) for x in m.geom_rgba[g])
            self.geoms.append(Geom(name, kind, tuple(float(x) for x in m.geom_size[g][:size]), (r, gr, b, a)))
        self._quat = np.zeros(4)

    def pose(self, theta_deg: Sequence[float]) -> list[tuple[np.ndarray, np.ndarray]]:
        """(position, wxyz) of every geom in `geoms` at these joint angles (deg, `channels` order)."""
        mj, d = self.mj, self.data
        for adr, value in zip(self._qadr, theta_deg, strict=True):
            d.qpos[adr] = float(value) * DEG
        mj.mj_kinematics(self.model, d)
        out = []
        for g in self.geom_ids:
            quat = np.zeros(4)
            mj.mju_mat2Quat(quat, d.geom_xmat[g])
            out.append((d.geom_xpos[g].copy(), quat))
        return out
