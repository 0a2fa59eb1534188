"""The UR5 model files: both parameter sets load, and differ only in the wrist inertias."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest
from pydrake.multibody.plant import MultibodyPlant

from safegrip.models import TABLE_II_ARM_POSITIONS, UR5_PARAMETER_SETS, add_ur5
from safegrip.models.ur5 import UR5_JOINT_NAMES

WRISTS = ("wrist_1_link", "wrist_2_link", "wrist_3_link")


@pytest.mark.parametrize("parameters", list(UR5_PARAMETER_SETS))
def test_ur5_loads_with_six_actuated_joints(parameters: str) -> None:
    plant = MultibodyPlant(0.0)
    arm = add_ur5(plant, parameters)
    plant.Finalize()
    assert plant.num_positions() == 6
    assert plant.num_actuators() == 6
    for name in UR5_JOINT_NAMES:
        assert plant.HasJointNamed(name, arm)
    # Masses of the reference table (../shared/reference/ur5.md).
    masses = [plant.GetBodyByName(n).default_mass() for n in ("shoulder_link", "upper_arm_link")]
    assert masses == pytest.approx([3.7, 8.393])


def test_unknown_parameter_set_names_the_valid_ones() -> None:
    with pytest.raises(ValueError, match="current, pre2019"):
        add_ur5(MultibodyPlant(0.0), "hydro")


def _inertials(path) -> tuple[ET.Element, dict[str, ET.Element]]:
    root = ET.parse(path).getroot()  # comments are dropped by the parser
    inertials = {}
    for link in root.iter("link"):
        inertial = link.find("inertial")
        if link.get("name") in WRISTS:
            link.remove(inertial)
            inertials[link.get("name")] = inertial
    return root, inertials


def test_pre2019_differs_from_current_only_in_the_wrist_inertias() -> None:
    current, current_wrists = _inertials(UR5_PARAMETER_SETS["current"])
    pre2019, pre_wrists = _inertials(UR5_PARAMETER_SETS["pre2019"])
    assert ET.tostring(current) == ET.tostring(pre2019)
    # The bug: r = 0.6 m -> izz = m r^2 / 2 with m = 1.219 (wrists 1, 2) and 0.1879 (wrist 3).
    for name, mass in zip(WRISTS, (1.219, 1.219, 0.1879)):
        izz = float(pre_wrists[name].find("inertia").get("izz"))
        assert izz == pytest.approx(mass * 0.6**2 / 2)
        assert float(current_wrists[name].find("inertia").get("izz")) < izz / 40


def test_table_ii_pose_points_the_tool_along_the_base_x_axis() -> None:
    plant = MultibodyPlant(0.0)
    add_ur5(plant)
    plant.Finalize()
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, TABLE_II_ARM_POSITIONS)
    R = plant.GetFrameByName("tool0").CalcPoseInWorld(context).rotation().matrix()
    tilt = np.degrees(np.arccos(R[0, 2]))
    # Table II's J2 + J3 + J4 = -1.8 deg, so the approach axis is 1.8 deg off the horizontal.
    assert tilt == pytest.approx(1.8, abs=1e-6)
