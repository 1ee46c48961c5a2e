"""Generated video scenes with exact ground truth: boxes, masks, trajectories, camera motion.

A scene is a short clip rendered from the photographs that scikit-image ships:
a static background, moving *sprites* (cars, pedestrians, a player, a disc) pasted
over it in depth order, optional static *occluders* in front of them, and optional
nuisances the course studies one at a time: Gaussian sensor noise, illumination
flicker and camera shake. Because the renderer places every object itself, the
ground truth is exact: which object each pixel shows, its tight box, its true
centre (also while it is hidden), and the camera transform of every frame.

Conventions
-----------
- Frames are BGR uint8, ``(T, H, W, 3)``, as ``cv2.VideoCapture`` gives them.
- Pixel ``(x, y)`` is column ``x``, row ``y``; integer coordinates are pixel centres.
- A sprite's ``path`` gives the position of its **centre** (the centre of its texture,
  ``((w - 1) / 2, (h - 1) / 2)`` in texture coordinates) in frame coordinates, at
  sub-pixel precision: sprites are resampled with bilinear interpolation
  (``cv2.warpAffine``), so integer positions paste the texture unchanged.
- Angles are in degrees, positive counter-clockwise *as seen on the screen* (the
  ``cv2.getRotationMatrix2D`` convention, with the y axis pointing down).
- ``camera[t] = (dx, dy, angle)`` defines the similarity transform that maps a point
  seen at ``p`` in the *reference view* (the unshaken view) to where it appears in
  frame ``t``::

      p_t = R(angle) (p - c) + c + (dx, dy),   c = ((W - 1) / 2, (H - 1) / 2)

  :func:`camera_matrix` returns it as a 2x3 matrix ``A_t``; ``cv2.warpAffine(frame,
  A_t, ..., flags=cv2.WARP_INVERSE_MAP)`` brings frame ``t`` back to the reference view.
- The random draws are deterministic per ``seed``: each kind of randomness (layout,
  shake, flicker, noise) has its own stream ``np.random.default_rng([seed, k])``, so
  switching noise on does not change the shake, and so on.

Layout
------
- :mod:`.types`: :class:`Sprite`, :class:`Scene` and its typed extras (:class:`Extras` and one
  subclass per builder with more ground truth);
- :mod:`.render`: the renderer (:func:`render`) and the geometry (:func:`camera_matrix`,
  :func:`boxes_from_masks`);
- :mod:`.textures`: the photographs (:func:`load_photo`) and the sprites' textures;
- :mod:`.builder`: the ``@builder`` decorator, which records a builder's arguments as
  ``Scene.params`` and registers it in :data:`SCENES`;
- one module per builder: :mod:`.parking_lot`, :mod:`.road`, :mod:`.field`,
  :mod:`.rotating_object`, :mod:`.shaky_camera`, :mod:`.slow_object`, :mod:`.stopping_object`.
"""

from __future__ import annotations

from .types import (Extras, FieldExtras, ParkingLotExtras, RoadExtras, RotatingObjectExtras, Scene,  # noqa: F401
                    ShakyCameraExtras, Sprite)
from .render import boxes_from_masks, camera_matrix, render  # noqa: F401
from .textures import load_photo  # noqa: F401
from .builder import SCENES  # noqa: F401
from .parking_lot import parking_lot  # noqa: F401
from .road import road  # noqa: F401
from .field import field  # noqa: F401
from .rotating_object import rotating_object, rotating_object_tracks  # noqa: F401
from .shaky_camera import shaky_camera  # noqa: F401
from .slow_object import slow_object  # noqa: F401
from .stopping_object import stopping_object  # noqa: F401

__all__ = [
    "Scene",
    "Sprite",
    "Extras",
    "render",
    "camera_matrix",
    "boxes_from_masks",
    "parking_lot",
    "road",
    "field",
    "rotating_object",
    "rotating_object_tracks",
    "shaky_camera",
    "slow_object",
    "stopping_object",
    "load_photo",
    "SCENES",
]
