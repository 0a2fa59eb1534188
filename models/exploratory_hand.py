"""The Exploratory Hand and its named variants (paper 003, section II-A, eq. 3-5; Fig. 5 cases).

The hand's bodies and geometry are in ``exploratory_hand_description/exploratory_hand.sdf``.
What differs between the variants is applied here, before ``Finalize``:

* the capstan drive's reflected inertia, on the closing actuator: Drake adds ``rho^2 * I`` to the
  mass matrix, with ``rho = N / r`` [rad/m] (motor angle per metre of finger travel) and
  ``I = I_rotor + I_capstan / N^2`` (the capstan turns N times slower than the rotor), so that
  ``rho^2 I = (I_rotor N^2 + I_capstan) / r^2`` -- the reflected term of eq. 5;
* the telescoping joint's spring (42 N/m) or, for ``eh_1dof``, a weld in place of that joint;
* the 200 g added mass, a body welded to the closing carriage.

Drake does not scale actuation by the gear ratio: a controller commanding this actuator gives the
joint force [N] directly and converts motor torque itself (tau_motor = F r / N).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import (
    Frame,
    ModelInstanceIndex,
    PrismaticSpring,
    SpatialInertia,
    UnitInertia,
)

HAND_SDF = Path(__file__).resolve().parent / "exploratory_hand_description" / "exploratory_hand.sdf"

CLOSING_JOINT = "eh_finger_x"
TELESCOPING_JOINT = "eh_finger_y"
CONTACT_FRAME = "finger_contact"
#: Drake's default name for the actuator the SDF parser adds to the closing joint.
CLOSING_ACTUATOR = CLOSING_JOINT


@dataclass(frozen=True)
class CapstanDrive:
    """Motor + capstan transmission of the closing axis (paper section II-A and II-B).

    The paper gives two numbers that fix the split between rotor and drum (r = 10 mm):
    13.5 g reflected at N = 1, i.e. I_rotor + I_capstan = 1.35e-6 kg m^2, and "about 6 kg" of
    motor reflected inertia at N = 26, i.e. I_rotor * 26^2 / r^2 = 6 kg -> I_rotor = 8.87e-7 kg m^2
    (8.9 g cm^2, the order of a maxon RE 25's rotor; the capstan-drive issue checks it against
    one datasheet winding), which leaves I_capstan = 4.63e-7 kg m^2 for the drum. Gearbox
    inertia is neglected.
    """

    rotor_inertia: float = 8.87e-7  # I_rotor [kg m^2]: 6 kg * r^2 / 26^2 (paper, section III-A)
    capstan_inertia: float = 4.63e-7  # I_capstan [kg m^2]: 1.35e-6 - I_rotor (paper, eq. 5)
    capstan_radius: float = 0.010  # r_capstan [m], paper
    gear_ratio: float = 1.0  # N, paper (direct drive)

    def reflected_mass(self) -> float:
        """(I_rotor N^2 + I_capstan) / r^2 [kg], the transmission term of eq. 5."""
        n, r = self.gear_ratio, self.capstan_radius
        return (self.rotor_inertia * n**2 + self.capstan_inertia) / r**2

    def drake_gear_ratio(self) -> float:
        """rho = N / r [rad/m]: motor angle per metre of finger travel."""
        return self.gear_ratio / self.capstan_radius

    def drake_rotor_inertia(self) -> float:
        """Inertia at the motor shaft [kg m^2] such that rho^2 I equals ``reflected_mass()``."""
        return self.rotor_inertia + self.capstan_inertia / self.gear_ratio**2


@dataclass(frozen=True)
class HandVariant:
    """A named build of the Exploratory Hand."""

    name: str
    description: str
    drive: CapstanDrive = field(default_factory=CapstanDrive)
    telescoping: bool = True  # False: the finger is welded to the carriage (no y joint)
    telescoping_spring_stiffness: float = 42.0  # [N/m], paper
    added_finger_mass: float = 0.0  # [kg], welded to the closing carriage


HAND_VARIANTS: dict[str, HandVariant] = {
    v.name: v
    for v in (
        HandVariant("eh", "as designed: direct-drive capstan finger with the telescoping joint"),
        HandVariant("eh_1dof", "without the telescoping joint", telescoping=False),
        HandVariant(
            "eh_added_mass", "with 200 g added to the finger (Fig. 5 b)", added_finger_mass=0.200
        ),
        HandVariant(
            "eh_geared",
            "the same motor behind a 26:1 gearbox (Fig. 5 c)",
            drive=replace(CapstanDrive(), gear_ratio=26.0),
        ),
    )
}


def hand_variant(name: str | HandVariant) -> HandVariant:
    """Looks a variant up by name; raises ValueError listing the valid names."""
    if isinstance(name, HandVariant):
        return name
    try:
        return HAND_VARIANTS[name]
    except KeyError:
        valid = ", ".join(HAND_VARIANTS)
        raise ValueError(f"unknown Exploratory Hand variant {name!r}; valid: {valid}") from None


def finger_masses_closed_form(
    variant: str | HandVariant, closing_link_mass: float, telescoping_link_mass: float
) -> tuple[float, float]:
    """(m_x, m_y) of the finger alone by eq. 4-5, from the link masses and the drive."""
    v = hand_variant(variant)
    m_x = closing_link_mass + telescoping_link_mass + v.added_finger_mass
    m_x += v.drive.reflected_mass()
    m_y = telescoping_link_mass if v.telescoping else float("inf")  # rigid in y without the joint
    return m_x, m_y


def add_exploratory_hand(
    plant: MultibodyPlant,
    variant: str | HandVariant = "eh",
    parent_frame: Frame | None = None,
    X_parent_hand: RigidTransform | None = None,
) -> ModelInstanceIndex:
    """Adds a hand variant to ``plant`` (before Finalize), its frame H welded to ``parent_frame``
    (world by default) at ``X_parent_hand``. Returns the hand's model instance."""
    v = hand_variant(variant)
    (hand,) = Parser(plant).AddModels(str(HAND_SDF))
    palm = plant.GetFrameByName("eh_palm", hand)
    plant.WeldFrames(
        parent_frame if parent_frame is not None else plant.world_frame(),
        palm,
        X_parent_hand if X_parent_hand is not None else RigidTransform(),
    )

    actuator = plant.GetJointActuatorByName(CLOSING_ACTUATOR, hand)
    actuator.set_default_gear_ratio(v.drive.drake_gear_ratio())
    actuator.set_default_rotor_inertia(v.drive.drake_rotor_inertia())

    telescoping = plant.GetJointByName(TELESCOPING_JOINT, hand)
    if v.telescoping:
        plant.AddForceElement(
            PrismaticSpring(
                telescoping, nominal_position=0.0, stiffness=v.telescoping_spring_stiffness
            )
        )
    else:
        # The finger rigidly on the carriage, at the telescoping joint's rest position (0).
        parent, child = telescoping.frame_on_parent(), telescoping.frame_on_child()
        plant.RemoveJoint(telescoping)
        plant.WeldFrames(parent, child, RigidTransform())

    if v.added_finger_mass > 0.0:
        carriage = plant.GetBodyByName("eh_closing_link", hand)
        # A 200 g brass slug of 20 mm radius, centred on the carriage.
        r = 0.02
        weight = plant.AddRigidBody(
            "eh_added_mass",
            hand,
            SpatialInertia(v.added_finger_mass, np.zeros(3), UnitInertia.SolidSphere(r)),
        )
        plant.WeldFrames(carriage.body_frame(), weight.body_frame(), RigidTransform())
    return hand
