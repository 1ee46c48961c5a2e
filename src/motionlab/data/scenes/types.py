"""The data types of a scene: the sprites it is made of, the clip and its ground truth, the typed extras."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields

import numpy as np

from ..video import to_gray

__all__ = [
    "Sprite",
    "Scene",
    "Extras",
    "ParkingLotExtras",
    "RoadExtras",
    "FieldExtras",
    "RotatingObjectExtras",
    "ShakyCameraExtras",
]


@dataclass
class Sprite:
    """Something pasted into the frames: a moving object, or a static occluder.

    Attributes
    ----------
    texture : ndarray (h, w, 3) uint8
        BGR appearance.
    alpha : ndarray (h, w) bool or float in [0, 1]
        Coverage: where the texture is opaque. The object's mask is ``alpha >= 0.5``
        after resampling.
    path : ndarray (T, 2) or (2,) float
        Centre position (x, y) in each frame (a single row: the same in every frame).
        A row of NaN means the sprite is not in the scene in that frame.
    label : str
        What it is ("car", "pedestrian", "vehicle", "player", ...).
    depth : float
        Distance from the camera: sprites are drawn far to near (larger depth first).
    angle : ndarray (T,) float, optional
        Rotation about its centre in degrees (counter-clockwise on screen).
    """

    texture: np.ndarray
    alpha: np.ndarray
    path: np.ndarray
    label: str = "object"
    depth: float = 0.0
    angle: np.ndarray | None = None


# --------------------------------------------------------------------------- extras


@dataclass(eq=False)  # Mapping.__eq__ (the generated one would compare arrays field by field)
class Extras(Mapping):
    """Ground truth beyond the common fields of :class:`Scene`, one typed field per entry.

    Every scene has the three fields below; a builder with more truth returns a subclass
    (:class:`ParkingLotExtras`, :class:`RoadExtras`, ...). An extras object is also a
    read-only mapping from field name to value (``scene.extra["gain"]`` is
    ``scene.extra.gain``); a field that is None is absent from the mapping.

    Attributes
    ----------
    gain : ndarray (T,)
        The flicker brightness factor of each frame.
    moving : ndarray (T, N) bool
        Whether object ``i + 1`` moved since the previous frame.
    background : ndarray (H, W, 3) uint8
        The true static background (reference view, no noise).
    """

    gain: np.ndarray
    moving: np.ndarray
    background: np.ndarray

    def __getitem__(self, key):
        if not isinstance(key, str) or key not in self._names() or getattr(self, key) is None:
            raise KeyError(key)
        return getattr(self, key)

    def __iter__(self):
        return (name for name in self._names() if getattr(self, name) is not None)

    def __len__(self) -> int:
        return sum(1 for _ in self)

    def _names(self) -> list[str]:
        return [f.name for f in fields(self)]


@dataclass(eq=False)
class ParkingLotExtras(Extras):
    """:class:`Extras` of :func:`~motionlab.data.scenes.parking_lot`.

    Attributes
    ----------
    inside : dict or None
        ``{"restricted": (T, N) bool}``: whether each object's true centre lies inside the
        restricted rectangle (None without ``restricted_area``).
    """

    inside: dict | None = None


@dataclass(eq=False)
class RoadExtras(Extras):
    """:class:`Extras` of :func:`~motionlab.data.scenes.road`: each vehicle's ``lane`` (N,) and ``speed`` (N,)."""

    lane: np.ndarray = None
    speed: np.ndarray = None


@dataclass(eq=False)
class FieldExtras(Extras):
    """:class:`Extras` of :func:`~motionlab.data.scenes.field`: the player's true ``velocity`` (T, 2), px/frame."""

    velocity: np.ndarray = None


@dataclass(eq=False)
class RotatingObjectExtras(Extras):
    """:class:`Extras` of :func:`~motionlab.data.scenes.rotating_object`.

    Attributes
    ----------
    center : ndarray (2,)
        The disc's centre.
    radius : float
    angle : ndarray (T,)
        Its rotation in each frame, degrees.
    """

    center: np.ndarray = None
    radius: float = None
    angle: np.ndarray = None


@dataclass(eq=False)
class ShakyCameraExtras(Extras):
    """:class:`Extras` of :func:`~motionlab.data.scenes.shaky_camera`.

    Attributes
    ----------
    intended : ndarray (T, 3)
        The intended (smooth) camera motion.
    shake : ndarray (T, 3)
        ``camera - intended``.
    reference : ndarray (H, W, 3) uint8
        The reference view (the same as ``background``).
    """

    intended: np.ndarray = None
    shake: np.ndarray = None
    reference: np.ndarray = None


# --------------------------------------------------------------------------- the scene


@dataclass
class Scene:
    """A rendered clip and its ground truth. Iterating over it yields its BGR frames.

    Attributes
    ----------
    name : str
    frames : ndarray (T, H, W, 3) uint8
        BGR frames.
    masks : ndarray (T, H, W) int16
        Id of the object visible at each pixel (0 = background or an occluder): the
        pixels the object's resampled alpha covers by at least one half. (Anti-aliased
        edge pixels covered less are tinted by the object but not in its mask.)
    boxes : list of dict
        Per frame ``{object_id: (x, y, w, h)}``, the tight box of the object's
        *visible* pixels (``masks == id``); objects not visible in a frame are absent.
    centers : ndarray (T, N, 2) float64
        True centre (x, y) of object ``i + 1`` in column ``i``, in frame coordinates
        (camera shake included), also while it is occluded; NaN when the centre is
        outside the frame (or the object is not in the scene).
    labels : dict
        ``{object_id: label}``.
    camera : ndarray (T, 3) float64
        ``(dx, dy, angle_deg)`` of each frame w.r.t. the reference view (see the package
        docstring and :func:`~motionlab.data.scenes.camera_matrix`); zeros without shake.
    occluded : ndarray (T, N) bool
        Object ``i + 1`` is mostly (more than half of its in-frame footprint) hidden by
        an occluder in that frame.
    regions : dict
        Named rectangles (x, y, w, h) in reference-view coordinates.
    fps : float
    params : dict
        The arguments the scene was made with (recorded by the builder decorator).
    extra : Extras
        Further ground truth, typed: :class:`Extras` (gain, moving, background) or the
        builder's subclass of it; also readable as a mapping, ``extra["gain"]``.
    """

    name: str
    frames: np.ndarray
    masks: np.ndarray
    boxes: list
    centers: np.ndarray
    labels: dict
    camera: np.ndarray
    occluded: np.ndarray
    regions: dict
    fps: float
    params: dict
    extra: Extras | Mapping = field(default_factory=dict)

    def gray(self) -> np.ndarray:
        """The frames in gray, (T, H, W) uint8, converted as :func:`motionlab.data.to_gray`."""
        return np.stack([to_gray(frame) for frame in self.frames])

    def __len__(self) -> int:
        return len(self.frames)

    def __iter__(self):
        return iter(self.frames)

    @property
    def object_ids(self) -> list[int]:
        return sorted(self.labels)

    @property
    def size(self) -> tuple[int, int]:
        """(H, W) of the frames."""
        return tuple(self.frames.shape[1:3])

    def __repr__(self) -> str:
        T, H, W = self.frames.shape[:3]
        return f"Scene({self.name!r}, {T} frames of {H}x{W}, objects {self.labels})"
