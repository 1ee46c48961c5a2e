"""The unit-1 checks both ways: a correct implementation written here passes, and a catalogue
of typical wrong implementations is rejected with the hint that explains it."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from motionlab import checks

# --------------------------------------------------------------------------- frame_difference


def fd_correct(frame1, frame2):
    return np.abs(frame2.astype(np.int16) - frame1.astype(np.int16)).astype(np.uint8)


def fd_correct_where(frame1, frame2):
    return np.where(frame2 > frame1, frame2 - frame1, frame1 - frame2)


FD_WRONG = {
    "wraparound": (lambda f1, f2: f2 - f1, r"uint8 wraparound"),
    "wraparound, other order": (lambda f1, f2: f1 - f2, r"uint8 wraparound"),
    "signed int16 without abs": (lambda f1, f2: f2.astype(np.int16) - f1, r"negative values.*absolute"),
    "float result": (lambda f1, f2: np.abs(f2.astype(np.float64) - f1), r"dtype is float64.*uint8"),
    "signed int16 result": (lambda f1, f2: np.abs(f2.astype(np.int16) - f1), r"dtype is int16"),
    "int8 in place of int16": (lambda f1, f2: np.abs(f2.astype(np.int8) - f1.astype(np.int8)).astype(np.uint8),
                               r"np\.int8 holds only -128\.\.127"),
    "saturating subtraction": (lambda f1, f2: np.clip(f2.astype(int) - f1, 0, 255).astype(np.uint8),
                               r"saturating subtraction"),
    "cv2.absdiff": (lambda f1, f2: cv2.absdiff(f1, f2), r"calls cv2\.absdiff"),
    "cv2.subtract twice": (lambda f1, f2: cv2.subtract(f2, f1) | cv2.subtract(f1, f2), r"calls cv2\.subtract"),
}


def test_frame_difference_passes_a_correct_implementation(capsys):
    assert checks.frame_difference(fd_correct) == 8
    assert "frame_difference: 8 cases passed" in capsys.readouterr().out
    checks.frame_difference(fd_correct_where)


@pytest.mark.parametrize("name", FD_WRONG)
def test_frame_difference_rejects(name):
    wrong, hint = FD_WRONG[name]
    with pytest.raises(AssertionError, match=hint):
        checks.frame_difference(wrong)


def test_frame_difference_rejects_the_reference_module():
    from motionlab import differencing

    with pytest.raises(AssertionError, match=r"calls motionlab\.differencing"):
        checks.frame_difference(lambda f1, f2: differencing.frame_difference(f1, f2))


def test_frame_difference_rejects_in_place_and_unfinished_and_non_function():
    def in_place(frame1, frame2):
        result = fd_correct(frame1, frame2)
        frame1[...] = 0  # a scratch buffer reused: the caller's frame is changed
        return result

    def unfinished(frame1, frame2):
        raise NotImplementedError()

    with pytest.raises(AssertionError, match=r"modified its argument"):
        checks.frame_difference(in_place)
    with pytest.raises(AssertionError, match=r"not implemented yet"):
        checks.frame_difference(unfinished)
    with pytest.raises(AssertionError, match=r"Pass the function itself"):
        checks.frame_difference(fd_correct(np.zeros((1, 1), np.uint8), np.zeros((1, 1), np.uint8)))


# --------------------------------------------------------------------------- threshold_mask


def tm_correct(diff, thresh=30):
    mask = np.zeros(diff.shape, np.uint8)
    mask[diff > thresh] = 255
    return mask


def tm_hard_coded(diff, thresh=30):
    return np.where(diff > 30, 255, 0).astype(np.uint8)


TM_WRONG = {
    ">= in place of >": (lambda d, thresh=30: np.where(d >= thresh, 255, 0).astype(np.uint8), r"use > \(strictly"),
    "0/1 mask": (lambda d, thresh=30: (d > thresh).astype(np.uint8), r"mask is 0/1"),
    "bool mask": (lambda d, thresh=30: d > thresh, r"mask is 0/1"),
    "inverted": (lambda d, thresh=30: np.where(d > thresh, 0, 255).astype(np.uint8), r"inverted"),
    "thresh ignored": (tm_hard_coded, r"you used 30 whatever the thresh"),
    "int64 result": (lambda d, thresh=30: np.where(d > thresh, 255, 0), r"dtype is int64"),
    "cv2.threshold": (lambda d, thresh=30: cv2.threshold(d, thresh, 255, cv2.THRESH_BINARY)[1],
                      r"calls cv2\.threshold"),
    "cv2.compare": (lambda d, thresh=30: cv2.compare(d, thresh, cv2.CMP_GT), r"calls cv2\.compare"),
}


def test_threshold_mask_passes_a_correct_implementation(capsys):
    assert checks.threshold_mask(tm_correct) == 9
    assert "threshold_mask: 9 cases passed" in capsys.readouterr().out


@pytest.mark.parametrize("name", TM_WRONG)
def test_threshold_mask_rejects(name):
    wrong, hint = TM_WRONG[name]
    with pytest.raises(AssertionError, match=hint):
        checks.threshold_mask(wrong)


def test_threshold_mask_rejects_a_wrong_parameter_name():
    with pytest.raises(AssertionError, match=r"unexpected keyword argument 'thresh'"):
        checks.threshold_mask(lambda diff, threshold=30: tm_correct(diff, threshold))


# --------------------------------------------------------------------------- motion_boxes


def mb_notes(mask, min_area=100):
    """The notes' loop, as written there (OpenCV's contour order, unsorted)."""
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    boxes = []
    for contour in contours:
        if cv2.contourArea(contour) > min_area:
            boxes.append(cv2.boundingRect(contour))
    return boxes


def _make(retrieval=cv2.RETR_EXTERNAL, keep=lambda c, a: cv2.contourArea(c) > a, box=lambda x, y, w, h: (x, y, w, h)):
    def motion_boxes(mask, min_area=100):
        contours = cv2.findContours(mask, retrieval, cv2.CHAIN_APPROX_SIMPLE)[-2]
        return [box(*cv2.boundingRect(c)) for c in contours if keep(c, min_area)]
    return motion_boxes


MB_WRONG = {
    "corners (x1, y1, x2, y2)": (_make(box=lambda x, y, w, h: (x, y, x + w, y + h)), r"corners \(x1, y1, x2, y2\)"),
    "inclusive corners": (_make(box=lambda x, y, w, h: (x, y, x + w - 1, y + h - 1)), r"corners"),
    "swapped x/y": (_make(box=lambda x, y, w, h: (y, x, h, w)), r"x and y are swapped"),
    "w, h one too small": (_make(box=lambda x, y, w, h: (x, y, w - 1, h - 1)), r"one pixel too small"),
    "min_area ignored": (_make(keep=lambda c, a: True), r"min_area=100 was not applied"),
    "min_area with >=": (_make(keep=lambda c, a: cv2.contourArea(c) >= a), r"exactly min_area=100 was kept"),
    "min_area fixed at the notes' 100": (_make(keep=lambda c, a: cv2.contourArea(c) > 100),
                                         r"you used 100 .* whatever the min_area argument"),
    "pixel count w*h": (_make(keep=lambda c, a: cv2.boundingRect(c)[2] * cv2.boundingRect(c)[3] > a),
                        r"pixel count \(or w\*h\)"),
    "RETR_LIST": (_make(retrieval=cv2.RETR_LIST), r"internal contours.*RETR_EXTERNAL"),
    "RETR_TREE": (_make(retrieval=cv2.RETR_TREE), r"internal contours.*RETR_EXTERNAL"),
    "float boxes": (_make(box=lambda x, y, w, h: (float(x), float(y), float(w), float(h))), r"must be integers"),
    "one array for all": (lambda mask, min_area=100: np.array(mb_notes(mask, min_area)).ravel(),
                          r"list of \(x, y, w, h\) boxes"),
}


def mb_numpy(mask, min_area=100):
    """A different correct route: boxes as an (N, 4) int array, reversed order."""
    return np.array(mb_notes(mask, min_area)[::-1], dtype=np.int64).reshape(-1, 4)


def test_motion_boxes_passes_the_notes_loop_in_any_order(capsys):
    assert checks.motion_boxes(mb_notes) == 9
    assert "motion_boxes: 9 cases passed" in capsys.readouterr().out
    checks.motion_boxes(mb_numpy)


@pytest.mark.parametrize("name", MB_WRONG)
def test_motion_boxes_rejects(name):
    wrong, hint = MB_WRONG[name]
    with pytest.raises(AssertionError, match=hint):
        checks.motion_boxes(wrong)


def test_motion_boxes_rejects_the_reference():
    from motionlab.differencing import motion_boxes

    with pytest.raises(AssertionError, match=r"calls motionlab\.differencing"):
        checks.motion_boxes(motion_boxes)


# --------------------------------------------------------------------------- clean_mask

def cm_correct(mask, open_size=0, close_size=0):
    out = mask.copy()
    if open_size:
        out = cv2.morphologyEx(out, cv2.MORPH_OPEN, np.ones((open_size, open_size), np.uint8))
    if close_size:
        out = cv2.morphologyEx(out, cv2.MORPH_CLOSE, np.ones((close_size, close_size), np.uint8))
    return out


def cm_erode_dilate(mask, open_size=0, close_size=0):
    """A different correct route: the four elementary steps, with getStructuringElement."""
    out = mask
    if open_size:
        square = cv2.getStructuringElement(cv2.MORPH_RECT, (open_size, open_size))
        out = cv2.dilate(cv2.erode(out, square), square)
    if close_size:
        square = cv2.getStructuringElement(cv2.MORPH_RECT, (close_size, close_size))
        out = cv2.erode(cv2.dilate(out, square), square)
    return out.copy()


def _cm_steps(first, second):
    def wrong(mask, open_size=0, close_size=0):
        out = mask.copy()
        for operation, size in ((first, open_size), (second, close_size)):
            if size:
                out = cv2.morphologyEx(out, operation, np.ones((size, size), np.uint8))
        return out
    return wrong


def cm_closed_first(mask, open_size=0, close_size=0):
    return cm_correct(cm_correct(mask, close_size=close_size), open_size=open_size)


def cm_no_skip(mask, open_size=0, close_size=0):
    out = cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((open_size, open_size), np.uint8))
    return cv2.morphologyEx(out, cv2.MORPH_CLOSE, np.ones((close_size, close_size), np.uint8))


def cm_scipy(mask, open_size=0, close_size=0):
    from scipy import ndimage

    out = mask > 0
    if open_size:
        out = ndimage.binary_opening(out, np.ones((open_size, open_size), bool))
    if close_size:
        out = ndimage.binary_closing(out, np.ones((close_size, close_size), bool))
    return (255 * out).astype(np.uint8)


CM_WRONG = {
    "closing before opening": (cm_closed_first, r"closed first and opened after"),
    "erosion for the opening": (_cm_steps(cv2.MORPH_ERODE, cv2.MORPH_CLOSE), r"erosion only"),
    "dilation for the closing": (_cm_steps(cv2.MORPH_OPEN, cv2.MORPH_DILATE), r"dilation only"),
    "size 0 not skipped": (cm_no_skip, r"size of 0 means: skip"),
    "scipy.ndimage borders": (cm_scipy, r"wrong at its border"),
    "0/1 mask": (lambda mask, open_size=0, close_size=0: (cm_correct(mask, open_size, close_size) > 0).astype(np.uint8),
                 r"0/1"),
    "float mask": (lambda mask, open_size=0, close_size=0: cm_correct(mask, open_size, close_size).astype(float),
                   r"dtype is float64"),
}


def test_clean_mask_passes_two_correct_implementations(capsys):
    assert checks.clean_mask(cm_correct) == 7
    assert "clean_mask: 7 cases passed" in capsys.readouterr().out
    checks.clean_mask(cm_erode_dilate)


@pytest.mark.parametrize("name", CM_WRONG)
def test_clean_mask_rejects(name):
    wrong, hint = CM_WRONG[name]
    with pytest.raises(AssertionError, match=hint):
        checks.clean_mask(wrong)


def test_clean_mask_rejects_the_reference_and_in_place_work():
    from motionlab.differencing import clean_mask

    with pytest.raises(AssertionError, match=r"calls motionlab\.differencing"):
        checks.clean_mask(lambda mask, open_size=0, close_size=0: clean_mask(mask, open_size=open_size,
                                                                             close_size=close_size))

    def in_place(mask, open_size=0, close_size=0):
        mask[:] = cm_correct(mask, open_size, close_size)
        return mask

    with pytest.raises(AssertionError, match=r"modif"):
        checks.clean_mask(in_place)
