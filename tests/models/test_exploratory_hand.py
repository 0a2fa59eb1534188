"""Exploratory Hand model and variants against the paper's eq. 3-5 and the stated mounting."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.multibody.plant import MultibodyPlant

from safegrip.models import HAND_VARIANTS, add_exploratory_hand, load_arm_with_hand
from safegrip.models.exploratory_hand import (
    CLOSING_ACTUATOR,
    TELESCOPING_JOINT,
    CapstanDrive,
    finger_masses_closed_form,
)


def _hand_alone(variant: str):
    plant = MultibodyPlant(0.0)
    hand = add_exploratory_hand(plant, variant)
    plant.Finalize()
    return plant, hand, plant.CreateDefaultContext()


def test_eq5_reflected_mass_is_13_5_grams_and_drake_reflects_it() -> None:
    drive = CapstanDrive()
    assert drive.reflected_mass() == pytest.approx(0.0135, rel=1e-3)
    # Drake's reflected inertia rho^2 I equals eq. 5's transmission term.
    rho, inertia = drive.drake_gear_ratio(), drive.drake_rotor_inertia()
    assert rho**2 * inertia == pytest.approx(drive.reflected_mass(), rel=1e-12)


def test_finger_alone_matches_the_paper_within_one_percent() -> None:
    plant, _, context = _hand_alone("eh")
    A = plant.CalcMassMatrix(context)
    assert A[0, 0] == pytest.approx(0.0505, rel=0.01)  # m_x, paper 50.5 g
    assert A[1, 1] == pytest.approx(0.00656, rel=0.01)  # m_y, paper 6.56 g


@pytest.mark.parametrize("variant", list(HAND_VARIANTS))
def test_closed_form_eq5_agrees_with_the_drake_mass_matrix(variant: str) -> None:
    plant, hand, context = _hand_alone(variant)
    m_c = plant.GetBodyByName("eh_closing_link", hand).default_mass()
    m_t = plant.GetBodyByName("eh_telescoping_link", hand).default_mass()
    m_x, m_y = finger_masses_closed_form(variant, m_c, m_t)
    A = plant.CalcMassMatrix(context)
    assert A[0, 0] == pytest.approx(m_x, rel=1e-12)
    if HAND_VARIANTS[variant].telescoping:
        assert A.shape == (2, 2)
        assert A[1, 1] == pytest.approx(m_y, rel=1e-12)
        assert A[0, 1] == pytest.approx(0.0, abs=1e-15)  # A_EH is diagonal (eq. 3)
    else:
        assert A.shape == (1, 1)


def test_geared_variant_reflects_kilograms() -> None:
    plant, hand, context = _hand_alone("eh_geared")
    actuator = plant.GetJointActuatorByName(CLOSING_ACTUATOR, hand)
    assert actuator.default_gear_ratio() == pytest.approx(2600.0)  # 26 / 0.01 m
    # The paper: "about 6 kg" of motor reflected inertia, plus the links and the drum.
    assert plant.CalcMassMatrix(context)[0, 0] == pytest.approx(6.0, rel=0.05)


def test_telescoping_spring_is_42_newtons_per_metre() -> None:
    plant, hand, context = _hand_alone("eh")
    joint = plant.GetJointByName(TELESCOPING_JOINT, hand)
    joint.set_translation(context, -0.01)
    assert plant.CalcPotentialEnergy(context) == pytest.approx(0.5 * 42.0 * 0.01**2)


def test_unknown_variant_error_lists_the_valid_ones() -> None:
    with pytest.raises(ValueError, match="eh, eh_1dof, eh_added_mass, eh_geared"):
        load_arm_with_hand(MultibodyPlant(0.0), "eh_3dof")


def test_mounting_makes_the_hand_plane_horizontal_at_table_ii(arm_with_hand) -> None:
    system = arm_with_hand("eh")
    plant = system.plant
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, system.table_ii_positions())
    x, y, z = system.hand_axes_in_world(context).T
    tilt = np.radians(1.8)  # of the Table II pose itself, see test_ur5
    assert x == pytest.approx([0.0, -1.0, 0.0], abs=1e-12)  # closing along the base's -y
    assert y == pytest.approx([np.cos(tilt), 0.0, np.sin(tilt)], abs=1e-9)  # telescoping: reach
    assert z == pytest.approx([-np.sin(tilt), 0.0, np.cos(tilt)], abs=1e-9)  # up
    assert plant.num_positions() == 8


def test_one_dof_variant_has_no_telescoping_joint(arm_with_hand) -> None:
    system = arm_with_hand("eh_1dof")
    assert system.plant.num_positions() == 7
    assert not system.plant.HasJointNamed(TELESCOPING_JOINT, system.hand)
