"""Collect seafood animals on a 10 x 10 m patch around the dive start (the default mission).

The paper's field procedure (Gong et al. 2019): hover and search, sink to the bottom, pick the
animal with the soft arm, place it in the basket; then come back up.
"""


async def mission(rov):
    """collect: search a 10 x 10 m patch, pick and place every animal found"""
    await rov.dive(to_altitude=0.6)
    async for target in rov.search(
        area=rov.patch(10, 10), pattern="lawnmower", species={"sea_cucumber", "urchin", "scallop"}
    ):
        if await rov.pick(target):
            await rov.place("basket")
        if rov.basket.full:
            break
    await rov.surface()
