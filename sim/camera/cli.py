"""``seapick sim render top|side --seed N -o frame.jpg``: one frame of a seeded scene, no stack.

By default the vehicle hovers over the animal nearest the dive start with the camera framing it
(``--animal K`` picks another, ``--north/--east`` a spot); ``--truth`` prints the ground truth
(each visible animal's species and pixel box) as JSON.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

from shared.cliargs import finite, finite_in, from_param, int_in, writable_path
from shared.config import ConfigError
from sim.camera import DEFAULT_HFOV_DEG, PARAMS
from sim.world.params import WORLD_PARAMS


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("camera", choices=("top", "side"), help="which camera")
    parser.add_argument(
        "--seed",
        type=from_param(WORLD_PARAMS.by_name["world_seed"]),
        default=1,
        help="world seed (default 1)",
    )
    parser.add_argument(
        "-o",
        "--output",
        type=writable_path(".jpg", ".jpeg", ".png"),
        default="frame.jpg",
        help="image file (.jpg or .png)",
    )
    for option, name, text in (
        ("--width", "width", "pixels (default 640)"),
        ("--height", "height", "pixels (default 480)"),
        ("--hfov", "hfov_deg", "horizontal field of view, deg (default: the camera's)"),
    ):  # the image options are sim.camera's own params: the same bounds as in a launch file
        declared = PARAMS.by_name[name]
        parser.add_argument(option, type=from_param(declared), default=declared.default, help=text)
    parser.add_argument(
        "--animal",
        type=int_in(0, None),
        help="frame this animal (default: the one nearest the dive start)",
    )
    patch = WORLD_PARAMS.by_name["patch_size_m"].maximum
    near = finite_in(-patch, patch, "m")  # the largest patch of animals, and as far around it
    parser.add_argument("--north", type=near, help="frame this seabed point instead (m, NED)")
    parser.add_argument("--east", type=near, help="frame this seabed point instead (m, NED)")
    parser.add_argument(
        "--altitude",
        type=finite_in(0.05, 50.0, "m"),
        default=0.5,
        help="base_link above the seabed, 0.05..50 m (default 0.5)",
    )
    parser.add_argument(
        "--yaw", type=finite("deg"), default=0.0, help="heading, deg (default 0: north)"
    )
    parser.add_argument("--no-arm", action="store_true", help="leave the arm out")
    parser.add_argument(
        "--quality",
        type=from_param(PARAMS.by_name["jpeg_quality"]),
        default=90,
        help="JPEG quality (default 90)",
    )
    parser.add_argument(
        "--world",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a world parameter (sim/world/params.py), e.g. turbidity=2",
    )
    parser.add_argument("--truth", action="store_true", help="print the visible animals as JSON")
    parser.set_defaults(func=run)


def _world_values(items: list[str], seed: int) -> dict:
    values: dict = {"world_seed": seed}
    for item in items:
        key, sep, raw = item.partition("=")
        if not sep:
            raise ConfigError("--world", item, "expected KEY=VALUE")
        try:
            values[key.strip()] = json.loads(raw)
        except json.JSONDecodeError:
            values[key.strip()] = raw
    return values


def run(args: argparse.Namespace) -> int:
    import cv2

    from sim.camera.geometry import CameraRig, pose_framing
    from sim.camera.parts import ArmView
    from sim.camera.renderer import Renderer, encode_jpeg
    from sim.camera.truth import visible_animals
    from sim.world import WORLD_PARAMS, generate

    prog = f"seapick sim render {args.camera}"
    out = Path(args.output)
    if out.suffix.lower() not in (".jpg", ".jpeg", ".png"):
        print(f"{prog}: {out}: the output must end in .jpg, .jpeg or .png", file=sys.stderr)
        return 2
    try:
        values = _world_values(args.world, args.seed)
        unknown = sorted(set(values) - set(WORLD_PARAMS.by_name))
        if unknown:
            raise ConfigError(
                "--world",
                unknown[0],
                f"unknown world parameter (known: {', '.join(sorted(WORLD_PARAMS.by_name))})",
            )
        # the image options are sim.camera's own params: the same bounds as in a launch file
        cam = PARAMS.load(
            {
                "name": args.camera,
                "width": args.width,
                "height": args.height,
                "hfov_deg": float(args.hfov),
                "jpeg_quality": args.quality,
            },
            "options",
        )
        world = generate(values)
        hfov = math.radians(cam.hfov_deg or DEFAULT_HFOV_DEG[args.camera])
        rig = CameraRig.of(args.camera, args.width, args.height, hfov)
    except (ConfigError, ValueError) as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return 2
    if (args.north is None) != (args.east is None):
        print(f"{prog}: give both --north and --east", file=sys.stderr)
        return 2
    if args.north is not None:
        north, east = args.north, args.east
    elif not world.animals:
        north, east = 0.0, 0.0
    else:
        if args.animal is not None and not 0 <= args.animal < len(world.animals):
            print(
                f"{prog}: world {args.seed} has animals 0..{len(world.animals) - 1}, not {args.animal}",
                file=sys.stderr,
            )
            return 2
        k = (
            args.animal
            if args.animal is not None
            else min(
                range(len(world.animals)),
                key=lambda i: math.hypot(world.animals[i].north_m, world.animals[i].east_m),
            )
        )
        north, east = world.animals[k].north_m, world.animals[k].east_m
    if not 0.05 <= args.altitude <= 50.0:
        print(f"{prog}: --altitude must be within 0.05..50 m", file=sys.stderr)
        return 2
    pose = pose_framing(rig, north, east, world.depth_m, args.altitude, math.radians(args.yaw))
    renderer = Renderer(world, rig)
    t0 = time.perf_counter()
    img = renderer.render(pose, None, None if args.no_arm else ArmView.rest(), 0)
    render_ms = (time.perf_counter() - t0) * 1e3
    try:
        if out.suffix.lower() == ".png":
            if not cv2.imwrite(str(out), img):
                raise OSError("OpenCV could not write it")
        else:
            out.write_bytes(encode_jpeg(img, args.quality))
    except OSError as exc:
        print(f"{prog}: cannot write {out}: {exc}", file=sys.stderr)
        return 1
    seen = visible_animals(world, rig, pose, min_size_px=4)
    if args.truth:
        print(
            json.dumps(
                {
                    "camera": args.camera,
                    "seed": args.seed,
                    "width": rig.width,
                    "height": rig.height,
                    "pose": {
                        "north_m": pose.north_m,
                        "east_m": pose.east_m,
                        "depth_m": pose.depth_m,
                        "yaw_rad": pose.yaw_rad,
                    },
                    "K": rig.calibration.K,
                    "animals": [
                        {
                            "id": v.id,
                            "species": v.species,
                            "bbox_px": list(v.bbox_px),
                            "range_m": round(v.range_m, 3),
                            "truncated": v.truncated,
                        }
                        for v in seen
                    ],
                }
            )
        )
    else:
        print(
            f"{out}: {args.camera} camera, world {args.seed}, {rig.width}x{rig.height}, "
            f"{len(seen)} animal(s) in view, rendered in {render_ms:.1f} ms"
        )
    return 0
