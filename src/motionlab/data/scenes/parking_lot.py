"""The notes' surveillance scenario: cars and pedestrians crossing a parking lot."""

from __future__ import annotations

import cv2
import numpy as np

from ..._validate import check_positive_int
from .builder import builder, common, line_path
from .render import LAYOUT, paste, render
from .textures import CAR_COLORS, car_sprite, fit, load_photo, pedestrian_sprite, tinted
from .types import ParkingLotExtras, Scene, Sprite

__all__ = ["parking_lot"]

WHITE = (225, 225, 225)


@builder
def parking_lot(n_frames=60, size=(240, 320), *, n_cars=2, n_pedestrians=2, restricted_area=True,
                noise=0.0, flicker=0.0, shake=0.0, seed=0, fps=25.0) -> Scene:
    """The notes' surveillance scenario: cars and pedestrians crossing a parking lot.

    A static asphalt background (scikit-image ``gravel``, darkened) with two rows of
    painted bays (some with parked cars, part of the background) and a driving aisle
    between them. Cars drive along the aisle, alternately left-to-right (upper lane)
    and right-to-left (lower lane), entering at different times. Pedestrians
    (smaller, about four times slower) walk up or down across the lot. With
    ``restricted_area``, ``regions["restricted"]`` is a yellow-marked rectangle in the
    top bay row that pedestrian 1 (the first pedestrian) walks into and stays in.

    Extra ground truth (:class:`ParkingLotExtras`): ``extra["inside"]["restricted"]`` (T, N)
    bool, whether each object's true centre lies inside the restricted rectangle (camera
    shake ignored: the region is fixed in the scene).

    Object ids: cars first (1..n_cars), then pedestrians.
    """
    T, H, W, nuisance = common(n_frames, size, noise, flicker, shake, seed, minimum=64)
    n_cars = check_positive_int(n_cars, "n_cars", minimum=0)
    n_pedestrians = check_positive_int(n_pedestrians, "n_pedestrians", minimum=0)
    if not isinstance(restricted_area, (bool, np.bool_)):
        raise TypeError(f"restricted_area must be a bool, got {type(restricted_area).__name__}")
    rng = np.random.default_rng([nuisance["seed"], LAYOUT])
    car_size = (max(8, round(0.18 * W)), max(5, round(0.1 * H)))  # (length, width)
    background, regions = _lot(rng, (H, W), car_size, restricted_area)
    car_speed = (W + car_size[0]) / (0.55 * T)
    sprites = _cars(rng, n_cars, T, (H, W), car_size, car_speed)
    sprites += _pedestrians(rng, n_pedestrians, T, (H, W), car_speed / 4, regions.get("restricted"))
    scene = render(background, sprites, T, name="parking_lot", fps=fps, **nuisance)
    scene.regions = regions
    inside = {"restricted": _inside(sprites, regions["restricted"], T)} if restricted_area else None
    scene.extra = ParkingLotExtras(**scene.extra, inside=inside)
    return scene


def _lot(rng, size, car_size, restricted_area) -> tuple[np.ndarray, dict]:
    """The background (asphalt, bays, parked cars, the restricted area) and its regions."""
    H, W = size
    car_len, car_wid = car_size
    background = tinted(fit(load_photo("gravel"), (H, W)), (0.55, 0.55, 0.58), offset=25)
    bay_w = max(car_wid + 6, round(0.11 * W))
    row_h = round(0.28 * H)
    for x in range(bay_w // 2, W, bay_w):
        cv2.line(background, (x, 0), (x, row_h), WHITE, 1)
        cv2.line(background, (x, H - 1 - row_h), (x, H - 1), WHITE, 1)
    cv2.line(background, (0, row_h), (W - 1, row_h), WHITE, 1)
    cv2.line(background, (0, H - 1 - row_h), (W - 1, H - 1 - row_h), WHITE, 1)
    regions = {}
    if restricted_area:
        regions["restricted"] = _restricted_area(background, row_h)
    # Parked cars (vertical, in bays outside the restricted area): static, so part of the background.
    bays = [(x + bay_w / 2, yc) for x in range(bay_w // 2, W - bay_w, bay_w)
            for yc in (row_h / 2, H - 1 - row_h / 2)]
    for bx, by in bays:
        if rng.uniform() < 0.5 and not (restricted_area and by < row_h and regions["restricted"][0] - bay_w < bx):
            color = CAR_COLORS[int(rng.integers(len(CAR_COLORS)))]
            texture, alpha = car_sprite(rng, min(car_len, round(0.8 * row_h)), car_wid, color)
            texture, alpha = np.rot90(texture).copy(), np.rot90(alpha).copy()
            canvas = background.astype(np.float32)
            paste(canvas, texture, alpha.astype(np.float32), (bx, by), 0.0)
            background = np.clip(np.rint(canvas), 0, 255).astype(np.uint8)
    return background, regions


def _restricted_area(background: np.ndarray, row_h: int) -> tuple[int, int, int, int]:
    """Paint the yellow hatched rectangle in the top bay row; return it as (x, y, w, h)."""
    H, W = background.shape[:2]
    rx, rw = round(0.62 * W), round(0.3 * W)
    ry, rh = round(0.03 * H), row_h - round(0.06 * H)
    cv2.rectangle(background, (rx, ry), (rx + rw - 1, ry + rh - 1), (0, 210, 240), 2)
    for k in range(-rh, rw, 10):  # hatching
        cv2.line(background, (rx + max(k, 0), ry + max(-k, 0)), (rx + min(k + rh, rw) - 1, ry + min(rw - k, rh) - 1),
                 (0, 170, 200), 1)
    return rx, ry, rw, rh


def _cars(rng, n_cars, T, size, car_size, car_speed) -> list[Sprite]:
    """Cars along the aisle, alternately left-to-right (upper lane) and right-to-left, entering in turn."""
    H, W = size
    car_len, car_wid = car_size
    lanes = (0.43 * H, 0.57 * H)
    sprites = []
    for k in range(n_cars):
        right = k % 2 == 0
        color = CAR_COLORS[int(rng.integers(len(CAR_COLORS)))]
        texture, alpha = car_sprite(rng, car_len, car_wid, color, facing_right=right)
        t0 = (k + rng.uniform(0.0, 0.5)) * 0.45 * T / max(n_cars, 1)
        x_start = -car_len / 2 if right else W - 1 + car_len / 2
        velocity = (car_speed * rng.uniform(0.85, 1.15) * (1 if right else -1), 0.0)
        path = line_path((x_start, lanes[k % 2]), velocity, t0, T)
        path[np.arange(T) < np.floor(t0)] = np.nan  # not yet in the scene
        sprites.append(Sprite(texture, alpha, path, "car", depth=1.0))
    return sprites


def _pedestrians(rng, n_pedestrians, T, size, ped_speed, restricted) -> list[Sprite]:
    """Pedestrians walking up or down; with a restricted area, the first walks into it and stays."""
    H, W = size
    ped_h, ped_w = max(8, round(0.12 * H)), max(4, round(0.04 * W))
    sprites = []
    for k in range(n_pedestrians):
        texture, alpha = pedestrian_sprite(rng, ped_h, ped_w)
        if k == 0 and restricted is not None:
            rx, ry, rw, rh = restricted
            goal = np.array([rx + rw * rng.uniform(0.35, 0.65), ry + rh * 0.55])
            start = np.array([goal[0] - rng.uniform(0.05, 0.15) * W, H - 1 + ped_h / 2])
            # Arrive at about 70 % of the clip, then stay there.
            distance = np.linalg.norm(goal - start)
            speed = max(ped_speed, distance / (0.7 * T))
            t = np.arange(T, dtype=np.float64)
            s = np.minimum(t * speed / distance, 1.0)[:, None]
            path = start + s * (goal - start)
        else:
            up = k % 2 == 1
            x = W * rng.uniform(0.1, 0.55)
            y_start = H - 1 + ped_h / 2 if up else -ped_h / 2
            drift = rng.uniform(-0.25, 0.25) * ped_speed
            t0 = rng.uniform(0.0, 0.4) * T
            path = line_path((x, y_start), (drift, -ped_speed if up else ped_speed), t0, T)
            path[np.arange(T) < np.floor(t0)] = np.nan
        sprites.append(Sprite(texture, alpha, path, "pedestrian", depth=0.5))
    return sprites


def _inside(sprites, rectangle, T) -> np.ndarray:
    """(T, N) bool: each sprite's centre inside the rectangle (x, y, w, h)."""
    rx, ry, rw, rh = rectangle
    paths = np.stack([np.asarray(s.path, float) for s in sprites], axis=1) if sprites else np.zeros((T, 0, 2))
    with np.errstate(invalid="ignore"):
        return (paths[..., 0] >= rx) & (paths[..., 0] < rx + rw) & (paths[..., 1] >= ry) & (paths[..., 1] < ry + rh)
