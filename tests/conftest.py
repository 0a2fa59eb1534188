"""Shared fixtures: plants are built once per session (pydrake keeps Python systems alive)."""

from __future__ import annotations

import functools
from collections.abc import Callable

import pytest
from pydrake.multibody.plant import MultibodyPlant

from safegrip.models import ArmWithHand, load_arm_with_hand


@functools.cache
def _arm_with_hand(variant: str | None, ur5_parameters: str) -> ArmWithHand:
    plant = MultibodyPlant(0.0)
    system = load_arm_with_hand(plant, variant, ur5_parameters)
    plant.Finalize()
    return system


@pytest.fixture(scope="session")
def arm_with_hand() -> Callable[..., ArmWithHand]:
    """``arm_with_hand(variant="eh", ur5_parameters="current")``: a finalised UR5 (+ hand)."""

    def get(variant: str | None = "eh", ur5_parameters: str = "current") -> ArmWithHand:
        return _arm_with_hand(variant, ur5_parameters)

    return get
