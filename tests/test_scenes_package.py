"""motionlab.data.scenes as a package: the builder registry, the recorded parameters, the typed extras."""

from __future__ import annotations

import numpy as np
import pytest

from motionlab.data import scenes

BUILDERS = ["parking_lot", "road", "field", "rotating_object", "shaky_camera", "slow_object", "stopping_object"]


def test_scenes_lists_every_builder_and_each_is_the_public_function():
    assert sorted(scenes.SCENES) == sorted(BUILDERS)
    for name in BUILDERS:
        assert scenes.SCENES[name] is getattr(scenes, name)
        assert callable(scenes.SCENES[name]) and scenes.SCENES[name].__name__ == name


def test_params_record_every_argument_with_its_default_in_signature_order():
    scene = scenes.road(n_frames=12, size=[100, 200], lanes=3, occlusion=True, seed=4)
    assert list(scene.params.items()) == [
        ("n_frames", 12), ("size", (100, 200)), ("n_vehicles", 4), ("lanes", 3), ("noise", 0.0), ("flicker", 0.0),
        ("shake", 0.0), ("seed", 4), ("fps", 25.0), ("occlusion", True)]
    assert "occlusion" not in scenes.road(n_frames=12).params  # recorded only when set
    slow = scenes.slow_object(n_frames=5, color=[10, 20, 30])
    assert slow.params["color"] == (10, 20, 30) and slow.params["object_size"] is None


def test_a_bad_argument_still_raises_the_builders_own_error():
    with pytest.raises(ValueError, match="lanes must be <= 4"):
        scenes.road(n_frames=5, lanes=5)
    with pytest.raises(TypeError, match="unexpected keyword"):
        scenes.field(n_frames=5, wind=3)


@pytest.mark.parametrize("name, kind, fields", [
    ("parking_lot", scenes.ParkingLotExtras, ["inside"]),
    ("road", scenes.RoadExtras, ["lane", "speed"]),
    ("field", scenes.FieldExtras, ["velocity"]),
    ("rotating_object", scenes.RotatingObjectExtras, ["center", "radius", "angle"]),
    ("shaky_camera", scenes.ShakyCameraExtras, ["intended", "shake", "reference"]),
    ("slow_object", scenes.Extras, []),
    ("stopping_object", scenes.Extras, []),
])
def test_extras_are_typed_and_read_as_a_mapping(name, kind, fields):
    scene = getattr(scenes, name)(n_frames=6)
    assert type(scene.extra) is kind
    assert sorted(scene.extra) == sorted(["gain", "moving", "background"] + fields)
    for key in scene.extra:
        assert scene.extra[key] is getattr(scene.extra, key)
    assert scene.extra.gain.shape == (6,) and scene.extra.moving.shape == (6, len(scene.labels))
    with pytest.raises(KeyError):
        scene.extra["no such entry"]


def test_an_extra_that_does_not_apply_is_absent_from_the_mapping():
    plain = scenes.parking_lot(n_frames=6, restricted_area=False)
    assert plain.extra.inside is None and "inside" not in plain.extra and "restricted" not in plain.regions
    assert plain.extra.get("inside") is None
    with pytest.raises(KeyError):
        plain.extra["inside"]
    marked = scenes.parking_lot(n_frames=6)
    assert marked.extra["inside"]["restricted"].shape == (6, len(marked.labels))
    assert np.array_equal(dict(marked.extra)["gain"], marked.extra.gain)
