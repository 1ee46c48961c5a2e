"""Traffic monitoring: vehicles driving left to right along horizontal lanes, optionally behind a pillar."""

from __future__ import annotations

import cv2
import numpy as np

from ..._validate import check_positive_int
from .builder import builder, common, line_path
from .render import LAYOUT, render
from .textures import CAR_COLORS, car_sprite, fit, load_photo, tinted
from .types import RoadExtras, Scene, Sprite

__all__ = ["road"]

WHITE = (230, 230, 230)


@builder(recorded_when_set=("occlusion",))
def road(n_frames=60, size=(240, 320), *, n_vehicles=4, lanes=2, occlusion=False, noise=0.0, flicker=0.0,
         shake=0.0, seed=0, fps=25.0) -> Scene:
    """Traffic monitoring: vehicles driving left to right along horizontal lanes.

    Lane 0 is the top lane; lane ``k`` is faster than lane ``k - 1`` (speeds grow by
    60 % from the slowest to the fastest lane), so vehicles in faster lanes overtake
    those in slower ones: vehicle 2 (lane 1, when ``lanes >= 2``) overtakes vehicle 1
    (lane 0) in mid-frame. Vehicles enter and leave the frame at different times, so
    tracks are born and die. Vehicles in one lane keep their distance.

    With ``occlusion``, a static brick pillar (a bridge support, not an object, 14 % of the width)
    stands across the road at 60 % of its width and hides most of each vehicle as it passes (``occluded`` says when;
    ``regions["pillar"]`` is its rectangle).

    Extra ground truth (:class:`RoadExtras`): ``extra["lane"]`` (N,) the lane of each vehicle and
    ``extra["speed"]`` (N,) its speed in px/frame.
    """
    T, H, W, nuisance = common(n_frames, size, noise, flicker, shake, seed, minimum=64)
    n_vehicles = check_positive_int(n_vehicles, "n_vehicles", minimum=0)
    lanes = check_positive_int(lanes, "lanes")
    if lanes > 4:
        raise ValueError(f"lanes must be <= 4, got {lanes}")
    if not isinstance(occlusion, (bool, np.bool_)):
        raise TypeError(f"occlusion must be a bool, got {type(occlusion).__name__}")
    rng = np.random.default_rng([nuisance["seed"], LAYOUT])
    road_top, road_bottom = round(0.2 * H), round(0.8 * H)
    background = _road_background((H, W), road_top, road_bottom, lanes)
    sprites, lane_of, speed_of = _vehicles(rng, n_vehicles, lanes, T, W, road_top, road_bottom)
    occluders, regions = [], {"road": (0, road_top, W, road_bottom - road_top)}
    if occlusion:
        pillar, regions["pillar"] = _pillar((H, W), road_top, road_bottom)
        occluders.append(pillar)
    scene = render(background, sprites, T, occluders=occluders, name="road", fps=fps, **nuisance)
    scene.regions = regions
    scene.extra = RoadExtras(**scene.extra, lane=np.array(lane_of, dtype=np.int64),
                             speed=np.array(speed_of, dtype=np.float64))
    return scene


def _road_background(size, road_top, road_bottom, lanes) -> np.ndarray:
    """Grass, an asphalt road between ``road_top`` and ``road_bottom``, its edge lines and dashed lane lines."""
    H, W = size
    lane_h = (road_bottom - road_top) / lanes
    background = tinted(fit(load_photo("grass"), (H, W)), (0.45, 0.85, 0.55))
    asphalt = tinted(fit(load_photo("gravel"), (road_bottom - road_top, W)), (0.5, 0.5, 0.52), offset=20)
    background[road_top:road_bottom] = asphalt
    cv2.line(background, (0, road_top + 1), (W - 1, road_top + 1), WHITE, 2)
    cv2.line(background, (0, road_bottom - 2), (W - 1, road_bottom - 2), WHITE, 2)
    dash = max(4, W // 20)
    for k in range(1, lanes):
        y = round(road_top + k * lane_h)
        for x in range(0, W, 2 * dash):
            cv2.line(background, (x, y), (x + dash - 1, y), WHITE, 1)
    return background


def _vehicles(rng, n_vehicles, lanes, T, W, road_top, road_bottom):
    """The vehicles, their lanes and speeds; vehicle 1 overtakes vehicle 0 in mid-frame."""
    lane_h = (road_bottom - road_top) / lanes
    base_length = max(8, round(0.17 * W))
    slowest = (W + 1.5 * base_length) / (0.75 * T)
    lane_speed = slowest * np.linspace(1.0, 1.6, lanes) if lanes > 1 else np.array([slowest])
    sprites, lane_of, speed_of, entry = [], [], [], []
    last_entry = {}  # lane -> (entry time, length) of the last vehicle
    for k in range(n_vehicles):
        lane = k % lanes
        length = round(base_length * (rng.uniform(1.3, 1.6) if rng.uniform() < 0.25 else rng.uniform(0.85, 1.1)))
        width = max(5, round(0.65 * lane_h))
        speed = lane_speed[lane]
        if k == 0:
            t0 = -0.1 * T  # already a little inside at frame 0
        elif k == 1 and lanes > 1:
            # Overtake vehicle 0 when it reaches mid-frame: both centres at x = W / 2 at time t_pass.
            t_pass = entry[0] + (W / 2 + base_length / 2) / lane_speed[0]
            t0 = t_pass - (W / 2 + length / 2) / speed
        else:
            t0 = rng.uniform(-0.2, 0.6) * T
        if lane in last_entry:  # keep a gap behind the previous vehicle of the lane
            previous_t0, previous_length = last_entry[lane]
            t0 = max(t0, previous_t0 + (previous_length + length) / (2 * speed) + 0.12 * W / speed)
        last_entry[lane] = (t0, length)
        color = CAR_COLORS[int(rng.integers(len(CAR_COLORS)))]
        texture, alpha = car_sprite(rng, length, width, color)
        y = road_top + (lane + 0.5) * lane_h
        path = line_path((-length / 2, y), (speed, 0.0), t0, T)
        sprites.append(Sprite(texture, alpha, path, "vehicle", depth=float(lanes - lane)))
        entry.append(t0)
        lane_of.append(lane)
        speed_of.append(speed)
    return sprites, lane_of, speed_of


def _pillar(size, road_top, road_bottom) -> tuple[Sprite, tuple[int, int, int, int]]:
    """The brick pillar across the road at 60 % of its width, and its rectangle (x, y, w, h)."""
    H, W = size
    pw, ph = max(4, round(0.14 * W)), road_bottom - road_top + 2 * max(2, round(0.05 * H))
    x, y = round(0.6 * W), road_top - max(2, round(0.05 * H))
    pillar = Sprite(fit(load_photo("brick"), (ph, pw)), np.ones((ph, pw), bool), (x + (pw - 1) / 2, y + (ph - 1) / 2),
                    "pillar")
    return pillar, (x, y, pw, ph)
