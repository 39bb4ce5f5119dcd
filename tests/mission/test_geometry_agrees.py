"""The vehicle's basket is described three times — where the sequencer opens the gripper, what
perception masks out, and the simulated world's basket — and they must agree."""

import pytest

from services.perception import PARAMS as PERCEPTION
from services.perception.selfmask import BASKET_MOUTH_M, BASKET_SIZE_M
from services.sequencer.settings import PARAMS as SEQUENCER
from services.sequencer.settings import Settings
from sim.world import generate
from sim.world.dynamics import WorldDynamics
from sim.world.model import Basket


def test_the_basket_is_the_same_everywhere():
    basket = Basket()
    assert tuple(SEQUENCER.defaults().basket_m) == pytest.approx(basket.drop_m)
    assert Settings.defaults().basket_m == pytest.approx(basket.drop_m)
    assert tuple(PERCEPTION.defaults().basket_mouth_m) == pytest.approx(basket.mouth_m)
    assert tuple(PERCEPTION.defaults().basket_size_m) == pytest.approx(basket.size_m)
    assert (
        pytest.approx(basket.mouth_m) == BASKET_MOUTH_M
        and pytest.approx(basket.size_m) == BASKET_SIZE_M
    )


def test_the_drop_point_is_over_the_basket_and_in_reach():
    import numpy as np

    from shared.frames import body_to_arm
    from shared.kinematics import reachable

    drop_arm = body_to_arm(np.asarray(Basket().drop_m))
    assert reachable(drop_arm)
    assert WorldDynamics(generate({"world_seed": 1})).over_basket(drop_arm)
