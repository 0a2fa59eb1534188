"""The UR5 carrying the Exploratory Hand on its flange, as in the paper's cabinet task.

Mounting: the hand frame H is the UR5 ``tool0`` frame turned +90 deg about tool0's x axis, so that

* H.y (telescoping) = tool0.z, the approach axis; at the Table II pose that is the base's +x (the
  reach), tilted 1.8 deg up because Table II's shoulder, elbow and wrist-1 angles sum to -1.8 deg;
* H.x (closing) = tool0.x, which at Table II is the base's -y;
* H.z = tool0.-y, which at Table II is the base's +z (up): the hand's (x, y) plane is horizontal.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame, ModelInstanceIndex

from .exploratory_hand import CONTACT_FRAME, HandVariant, add_exploratory_hand, hand_variant
from .ur5 import TABLE_II_ARM_POSITIONS, add_ur5

#: Pose of the hand frame H in the UR5 tool0 frame.
X_TOOL0_HAND = RigidTransform(RotationMatrix.MakeXRotation(np.pi / 2))


@dataclass(frozen=True)
class ArmWithHand:
    """Handles to an arm + hand added to a plant."""

    plant: MultibodyPlant
    arm: ModelInstanceIndex
    hand: ModelInstanceIndex | None
    variant: HandVariant | None

    @property
    def flange_frame(self) -> Frame:
        return self.plant.GetFrameByName("tool0", self.arm)

    @property
    def contact_frame(self) -> Frame:
        """The finger's contact point, or the flange for the arm alone."""
        if self.hand is None:
            return self.flange_frame
        return self.plant.GetFrameByName(CONTACT_FRAME, self.hand)

    def hand_axes_in_world(self, context) -> np.ndarray:
        """3x3 matrix whose columns are H.x (closing), H.y (telescoping), H.z in world."""
        R_WT = self.flange_frame.CalcPoseInWorld(context).rotation()
        return (R_WT @ X_TOOL0_HAND.rotation()).matrix()

    def table_ii_positions(self) -> np.ndarray:
        """The plant's position vector at the paper's Table II pose (finger joints at 0)."""
        q = np.zeros(self.plant.num_positions())
        self.plant.SetPositionsInArray(self.arm, TABLE_II_ARM_POSITIONS, q)
        return q


def load_arm_with_hand(
    plant: MultibodyPlant,
    variant: str | HandVariant | None = "eh",
    ur5_parameters: str = "current",
) -> ArmWithHand:
    """Adds the UR5 (base welded to world) and, unless ``variant`` is None, a hand variant on its
    flange. Call before ``plant.Finalize()``. Unknown names raise ValueError listing valid ones."""
    v = hand_variant(variant) if variant is not None else None
    arm = add_ur5(plant, ur5_parameters)
    hand = None
    if v is not None:
        hand = add_exploratory_hand(plant, v, plant.GetFrameByName("tool0", arm), X_TOOL0_HAND)
    return ArmWithHand(plant, arm, hand, v)
