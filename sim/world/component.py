"""The ``sim.world`` component: the seeded world's dynamics on the bus (sim/world/dynamics.py).

Subscribes to ``sim/vehicle/truth`` and ``sim/arm/truth``, publishes ``sim/world/state`` (at
``rate_hz`` and at once on every change, faster while an animal is carried) and
``sim/world/event`` (grasp outcomes), and serves ``sim/world/cmd/inject`` (move an animal).
"""

from __future__ import annotations

from shared.bus import Reject
from shared.messages import Accepted, ArmTruth, SimVehicleTruth, SimWorldEvent, SimWorldInject
from shared.topics import topic
from sim.world.dynamics import WorldDynamics
from sim.world.generate import generate

STATE = topic("sim/world/state")
EVENT = topic("sim/world/event")
INJECT = topic("sim/world/cmd/inject")
CARRY_RATE_HZ = 10.0


async def run(config, bus, clock, health) -> None:
    world = generate(dict(config))
    dyn = WorldDynamics(world, disturb_m=config.disturb_m)
    health.figures["animals"] = len(world.animals)

    def publish() -> None:
        bus.publish(STATE, dyn.state.to_message(clock.now_ns()))
        dyn.changed = False

    def on_vehicle(msg: SimVehicleTruth) -> None:
        dyn.on_vehicle(msg)

    def on_arm(msg: ArmTruth) -> None:
        for event in dyn.on_arm(msg):
            bus.publish(EVENT, event)
            health.count(f"{event.kind}.{'ok' if event.success else 'failed'}")
        if dyn.changed and not _carrying(dyn):
            publish()

    def on_inject(req: SimWorldInject) -> Accepted:
        if (req.offset_ne_m is None) == (req.to_ne_m is None):
            raise Reject("give exactly one of offset_ne_m or to_ne_m")
        try:
            a = dyn.state.animal(req.animal_id)
            n, e = req.to_ne_m or (a.north_m + req.offset_ne_m[0], a.east_m + req.offset_ne_m[1])
            dyn.move(req.animal_id, n, e)
        except (KeyError, ValueError) as exc:
            raise Reject(str(exc).strip("'\"")) from None
        bus.publish(
            EVENT,
            SimWorldEvent(
                stamp_ns=clock.now_ns(),
                kind="moved",
                animal_id=req.animal_id,
                species=world.animals[req.animal_id].species,
                success=True,
                north_m=float(n),
                east_m=float(e),
            ),
        )
        publish()
        return Accepted(detail=f"animal {req.animal_id} now at ({n:.2f}, {e:.2f}) m")

    bus.subscribe(topic("sim/vehicle/truth"), on_vehicle)
    bus.subscribe(topic("sim/arm/truth"), on_arm)
    bus.serve(INJECT, on_inject)
    health.ok()
    publish()
    period = 1.0 / config.rate_hz
    last = clock.now()
    async for now in clock.every(1.0 / CARRY_RATE_HZ):
        carrying = _carrying(dyn)
        if (carrying and dyn.changed) or now - last >= period:
            publish()
            last = now
        health.figures["in_basket"] = len(dyn.state.in_basket())
        health.figures["lookalikes_in_basket"] = len(dyn.state.lookalikes_in_basket())


def _carrying(dyn: WorldDynamics) -> bool:
    return dyn.state.held() is not None or dyn.state.held_lookalike() is not None
