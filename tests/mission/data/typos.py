# ruff: noqa
"""typos: a mission with the mistakes users make (tests/mission/test_plan_check.py)."""


async def mission(rov):
    await rov.dive(to_dept=2.0)
    await rov.dive(to_depth=55)
    rov.wait(1.0)
    await rov.vehicle.hold_dept(2.0)
    async for target in rov.search(species={"urchin"}, patern="lawnmower"):
        pass
    async for target in rov.search(species={"urchin"}):
        if await rov.pik(target):
            await rov.place("basket")
        if await rov.pick(target, retry=2):
            await rov.place("bucket")
        await rov.arm.goto((0.3, 0.0, -0.1))
        await rov.arm.grip("shut")
        if rov.basket.ful:
            break
    for t in rov.search(pattern="zigzag"):
        pass
    await rov.arm.goto
    if rov.sensors_ok:
        await rov.patch(10, 10)
    print(rov.telemetry.depht_m)
    await rov.place()
    await rvo.surface()
    await rov.surface()
