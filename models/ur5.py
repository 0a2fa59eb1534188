"""The Universal Robots UR5 arm, loaded offline from the project's own URDF files.

Two parameter sets are shipped (see ../shared/reference/ur5.md and the headers of the URDFs):

* ``current``  -- ros-industrial/universal_robot after the 2019-05-29 inertia fix (default).
* ``pre2019``  -- the same chain with the wrist-radius bug (r = 0.6 m for the three wrist
  cylinders), which the Exploratory Hand paper's Fig. 4 most likely used.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex

MODELS_DIR = Path(__file__).resolve().parent

UR5_PARAMETER_SETS: dict[str, Path] = {
    "current": MODELS_DIR / "ur5_description" / "ur5.urdf",
    "pre2019": MODELS_DIR / "ur5_description" / "ur5_pre2019.urdf",
}

UR5_JOINT_NAMES: tuple[str, ...] = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)

#: Exploratory Hand paper, Table II, joints J1-J6 [rad].
TABLE_II_ARM_POSITIONS = np.deg2rad([0.0, -55.0, 91.6, -38.4, 90.0, 180.0])


def ur5_urdf_path(parameters: str = "current") -> Path:
    """Path of the UR5 URDF for a parameter set name; raises ValueError naming the valid ones."""
    try:
        return UR5_PARAMETER_SETS[parameters]
    except KeyError:
        valid = ", ".join(UR5_PARAMETER_SETS)
        raise ValueError(f"unknown UR5 parameter set {parameters!r}; valid: {valid}") from None


def add_ur5(
    plant: MultibodyPlant, parameters: str = "current", weld_base: bool = True
) -> ModelInstanceIndex:
    """Adds the UR5 to ``plant`` (before Finalize) and, by default, welds ``base_link`` to world.

    Frames of note: ``base_link`` (the controller's base frame, z up, rotated pi about z from the
    DH base), ``tool0`` (the flange face, z along the tool axis).
    """
    (arm,) = Parser(plant).AddModels(str(ur5_urdf_path(parameters)))
    if weld_base:
        plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base_link", arm))
    return arm
