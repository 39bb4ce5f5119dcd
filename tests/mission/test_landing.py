"""Landing to pick (the Rov API's side): the mission lands above ``land_above_current_m_s``
(what the vehicle reports, else what the mission was told), and a vehicle service that does not
offer ``vehicle/cmd/land`` leaves it hovering."""

import asyncio
from types import SimpleNamespace

import pytest

from services.sequencer.links import LandUnavailable, VehicleLink
from services.sequencer.pick.approach import current_m_s, should_land
from services.sequencer.settings import Settings
from shared.clock import WallClock
from shared.messages import VehicleTelemetry


def picker(current: float, reported: float | None = None, no_landing: bool = False):
    telemetry = VehicleTelemetry(link="connected")
    if reported is not None:  # a vehicle service that reports the current (not yet a field)
        telemetry = SimpleNamespace(current_m_s=reported)
    rov = SimpleNamespace(settings=Settings.defaults(current_m_s=current), telemetry=telemetry)
    return SimpleNamespace(rov=rov, no_landing=no_landing)


def test_the_mission_lands_in_a_strong_current_only():
    assert Settings.defaults().land_above_current_m_s == 0.8
    assert not should_land(picker(0.2)) and should_land(picker(2.0))
    assert current_m_s(picker(0.2, reported=1.5)) == 1.5 and should_land(picker(0.2, reported=1.5))
    assert not should_land(picker(2.0, no_landing=True))  # the vehicle cannot land: hover


def test_a_vehicle_service_without_the_land_command_is_unavailable(bus_factory):
    async def main():
        bus = bus_factory("sequencer", loop=asyncio.get_running_loop())
        link = VehicleLink(bus, WallClock(), 40.0)
        with pytest.raises(LandUnavailable, match="vehicle/cmd/land"):
            await link.land(timeout_s=5.0)
        with pytest.raises(LandUnavailable):
            await link.lift(timeout_s=5.0)

    asyncio.run(main())
