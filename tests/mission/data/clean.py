import asyncio


async def grab(rov, target):
    if await rov.pick(target, retries=1):
        return await rov.place("basket")
    return False


async def mission(rov):
    """clean: many API uses, none wrong"""
    await rov.dive(to_altitude=0.6, timeout_s=120)
    await asyncio.gather(rov.arm.open(), rov.wait(0.5))
    ready = await rov.until(lambda: rov.arm.state is None or rov.arm.state.link == "connected", 5)
    area = rov.patch(6, 6, center=(1.0, 2.0))
    async with rov.timeout(600):
        async for target in rov.search(area=area, species={"urchin"}, altitude_m=0.6):
            rov.note(f"{target.species} #{target.id} at {target.position_ned_m}")
            if await grab(rov, target):
                rov.note(f"{rov.basket.count} of {rov.basket.capacity}")
            if rov.basket.full or not rov.sensors_ok():
                break
    for t in rov.targets:
        if t.status == "picked":
            rov.note(str(t.distance_to(*rov.position_ne())))
    coro = rov.vehicle.hold_heading(rov.heading_rad, wait=False)
    await coro
    task = asyncio.ensure_future(rov.wait(1.0))
    await task
    if rov.telemetry is not None and rov.telemetry.depth_m and ready:
        await rov.vehicle.hold_depth(max(rov.telemetry.depth_m - 0.5, 0.0))
    placed = await rov.collect(area, species={"scallop"}, max_animals=2)
    rov.note(str(placed))
    await rov.surface()
