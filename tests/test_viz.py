"""The shared plotting vocabulary: colour coding conventions, no mutation of inputs, animation caps."""

import re

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest

from motionlab import viz


def test_flow_colours_follow_the_middlebury_wheel():
    # Middlebury's flowToColor (Baker et al. 2011), image y pointing down: right (+x) is red,
    # left (-x) cyan-blue, down (+y) orange-yellow, up (-y) blue-violet.
    U = np.array([[1.0, -1.0, 0.0, 0.0]])
    V = np.array([[0.0, 0.0, 1.0, -1.0]])
    rgb = viz.flow_to_color(U, V, max_magnitude=1.0).astype(int)
    right, left, down, up = rgb[0]
    assert right[0] == 255 and right[1] < 20 and right[2] < 20, right
    assert left[0] < 20 and left[1] > 200 and left[2] > 200, left
    assert up[2] == 255 and up[1] < 20 and 30 < up[0] < 200, up
    assert down[0] == 255 and 100 < down[1] < 255 and down[2] < 20, down


def test_zero_flow_is_white_and_unknown_is_black():
    rgb = viz.flow_to_color(np.array([[0.0, np.nan]]), np.array([[0.0, 0.0]]))
    assert rgb[0, 0].tolist() == [255, 255, 255]
    assert rgb[0, 1].tolist() == [0, 0, 0]


def test_flow_to_color_rejects_mismatched_shapes():
    with pytest.raises(ValueError, match="U and V"):
        viz.flow_to_color(np.zeros((2, 2)), np.zeros((2, 3)))


def test_draw_boxes_does_not_touch_its_input():
    frame = np.zeros((20, 30), np.uint8)
    out = viz.draw_boxes(frame, [(2, 3, 5, 4)])
    assert frame.max() == 0
    assert out.shape == (20, 30, 3)
    assert out[3, 2].tolist() == [0, 255, 0] and out[6, 6].tolist() == [0, 255, 0]  # corners of a 5x4 box
    assert out[4, 3].tolist() == [0, 0, 0]  # inside stays untouched


def test_draw_tracks_accepts_float_points():
    tracks = np.array([[[1.4, 2.6], [5.5, 5.2], [np.nan, np.nan]]])
    out = viz.draw_tracks(np.zeros((10, 10, 3), np.uint8), tracks)
    assert out[5, 6].any() or out[5, 5].any()


def _embedded_frames(html: str) -> list[int]:
    """The indices of the frames that a to_jshtml animation embeds, in order."""
    return [int(k) for k in re.findall(r'frames\[(\d+)\] = "data:image/png;base64,', html)]


def test_animate_caps_the_number_of_frames():
    frames = [np.full((8, 8), i, np.uint8) for i in range(100)]
    assert _embedded_frames(viz.animate(frames, max_frames=5).data) == [0, 1, 2, 3, 4]
    assert _embedded_frames(viz.animate(frames[:12], max_frames=50).data) == list(range(12))  # under the cap: all


def test_show_images_and_contact_sheet_return_figures():
    import matplotlib.pyplot as plt

    frames = [np.full((8, 12, 3), i * 20, np.uint8) for i in range(10)]
    fig = viz.contact_sheet(frames, count=4)
    assert len([ax for ax in fig.axes if ax.images]) == 4
    plt.close("all")
    with pytest.raises(ValueError, match="empty"):
        viz.show_images([])


def test_progress_yields_every_item_and_writes_nothing_to_stdout(capsys):
    assert list(viz.progress(range(4), desc="frames")) == [0, 1, 2, 3]
    assert capsys.readouterr().out == ""


@pytest.mark.parametrize("call, match", [
    (lambda: viz.draw_boxes(np.zeros((8, 8)), [(1, 1, 2, 2)]), "frame must be a uint8 gray"),
    (lambda: viz.draw_boxes(np.zeros((8, 8, 4), np.uint8), [(1, 1, 2, 2)]), r"shape \(8, 8, 4\)"),
    (lambda: viz.quiver(np.zeros((8, 8)), np.zeros((8, 9))), "U and V must be 2-D arrays of one shape"),
    (lambda: viz.plot_band([0, 1, 2], [0.0, 1.0], [1.0, 1.0, 1.0]), "t, mean and std must be 1-D of one length"),
])
def test_plot_helpers_reject_mismatched_input_by_name(call, match):
    import matplotlib.pyplot as plt

    with pytest.raises(ValueError, match=match):
        call()
    plt.close("all")
