"""The unit-1 checks both ways: a correct implementation written here passes, and a catalogue
of typical wrong implementations is rejected with the hint that explains it."""

from __future__ import annotations

import itertools
import re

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
    "int64 result": (lambda d, thresh=30: np.where(d > thresh, 255, 0), r"dtype is int64.*OpenCV.*8-bit mask"),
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
    "min_area ignored": (_make(keep=lambda c, a: True), r"min_area \(here 100\) was not applied"),
    "min_area with >=": (_make(keep=lambda c, a: cv2.contourArea(c) >= a), r"exactly min_area \(here 100\) was kept"),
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

# The student builds each step from cv2.erode and cv2.dilate (the ready-made step is refused).
_STEPS = {cv2.MORPH_OPEN: lambda m, k: cv2.dilate(cv2.erode(m, k), k),
          cv2.MORPH_CLOSE: lambda m, k: cv2.erode(cv2.dilate(m, k), k),
          cv2.MORPH_ERODE: cv2.erode, cv2.MORPH_DILATE: cv2.dilate}


def _step(mask, operation, kernel):
    return _STEPS[operation](mask, kernel)


def cm_correct(mask, open_size=0, close_size=0):
    out = mask.copy()
    if open_size:
        out = _step(out, cv2.MORPH_OPEN, np.ones((open_size, open_size), np.uint8))
    if close_size:
        out = _step(out, cv2.MORPH_CLOSE, np.ones((close_size, close_size), np.uint8))
    return out


def cm_erode_dilate(mask, open_size=0, close_size=0):
    """A different correct route: the four elementary steps, with getStructuringElement."""
    out = mask
    if not open_size and not close_size:
        return mask.copy()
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
                out = _step(out, operation, np.ones((size, size), np.uint8))
        return out
    return wrong


def cm_closed_first(mask, open_size=0, close_size=0):
    return cm_correct(cm_correct(mask, close_size=close_size), open_size=open_size)


def cm_no_skip(mask, open_size=0, close_size=0):
    out = _step(mask, cv2.MORPH_OPEN, np.ones((open_size, open_size), np.uint8))
    return _step(out, cv2.MORPH_CLOSE, np.ones((close_size, close_size), np.uint8))


def cm_scipy(mask, open_size=0, close_size=0):
    from scipy import ndimage

    out = mask > 0
    if open_size:
        square = np.ones((open_size, open_size), bool)
        out = ndimage.binary_dilation(ndimage.binary_erosion(out, square), square)
    if close_size:
        square = np.ones((close_size, close_size), bool)
        out = ndimage.binary_erosion(ndimage.binary_dilation(out, square), square)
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


def _cm_ready_made(opening, closing):
    def ready_made(mask, open_size=0, close_size=0):
        out = mask.copy()
        if open_size:
            out = opening(out, open_size)
        if close_size:
            out = closing(out, close_size)
        return out
    return ready_made


CM_READY_MADE = {
    "cv2.morphologyEx": _cm_ready_made(lambda m, k: cv2.morphologyEx(m, cv2.MORPH_OPEN, np.ones((k, k), np.uint8)),
                                       lambda m, k: cv2.morphologyEx(m, cv2.MORPH_CLOSE, np.ones((k, k), np.uint8))),
    "scipy.ndimage.binary_opening": _cm_ready_made(
        lambda m, k: 255 * __import__("scipy.ndimage").ndimage.binary_opening(m > 0, np.ones((k, k))).astype(np.uint8),
        lambda m, k: 255 * __import__("scipy.ndimage").ndimage.binary_closing(m > 0, np.ones((k, k))).astype(np.uint8)),
}


@pytest.mark.parametrize("name", CM_READY_MADE)
def test_clean_mask_refuses_a_ready_made_opening(name):
    """The statement asks for erosions and dilations, so that the order is the student's to find."""
    with pytest.raises(AssertionError, match=rf"calls {re.escape(name)}\.\n  Hint: .*cv2\.erode and cv2\.dilate"):
        checks.clean_mask(CM_READY_MADE[name])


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


def _cm_kernel(kernel):
    def wrong(mask, open_size=0, close_size=0):
        out = mask.copy()
        for operation, size in ((cv2.MORPH_OPEN, open_size), (cv2.MORPH_CLOSE, close_size)):
            if size:
                out = _step(out, operation, kernel(size))
        return out
    return wrong


def cm_open_dilating_first(mask, open_size=0, close_size=0):
    out = mask.copy()
    if open_size:
        square = np.ones((open_size, open_size), np.uint8)
        out = cv2.erode(cv2.dilate(out, square), square)
    if close_size:
        out = _step(out, cv2.MORPH_CLOSE, np.ones((close_size, close_size), np.uint8))
    return out


def cm_close_eroding_first(mask, open_size=0, close_size=0):
    out = mask.copy()
    if open_size:
        out = _step(out, cv2.MORPH_OPEN, np.ones((open_size, open_size), np.uint8))
    if close_size:
        square = np.ones((close_size, close_size), np.uint8)
        out = cv2.dilate(cv2.erode(out, square), square)
    return out


CM_WRONG_ISSUE_14 = {
    "opening and closing swapped": (_cm_steps(cv2.MORPH_CLOSE, cv2.MORPH_OPEN),
                                    r"opening acts as a closing: the erosion and the dilation are in the wrong order"),
    "opening written dilate-then-erode": (cm_open_dilating_first, r"opening acts as a closing.*a single speck"),
    "closing written erode-then-dilate": (cm_close_eroding_first, r"closing acts as an opening.*a small hole"),
    "elliptical element": (_cm_kernel(lambda k: cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))),
                           r"not a full square \(an ellipse or a cross"),
    "cross element": (_cm_kernel(lambda k: cv2.getStructuringElement(cv2.MORPH_CROSS, (k, k))),
                      r"not a full square"),
    "(size, size) as the kernel": (_cm_kernel(lambda k: (k, k)), r"pair \(size, size\) where the kernel belongs"),
}


@pytest.mark.parametrize("name", CM_WRONG_ISSUE_14)
def test_clean_mask_names_the_morphology_mistakes(name):
    wrong, hint = CM_WRONG_ISSUE_14[name]
    with pytest.raises(AssertionError, match=hint):
        checks.clean_mask(wrong)


def test_clean_mask_swapped_on_both_steps_is_named_when_the_single_steps_pass():
    def swapped_only_when_both(mask, open_size=0, close_size=0):
        if open_size and close_size:
            return _cm_steps(cv2.MORPH_CLOSE, cv2.MORPH_OPEN)(mask, open_size, close_size)
        return cm_correct(mask, open_size, close_size)

    with pytest.raises(AssertionError, match=r"opening and closing are swapped"):
        checks.clean_mask(swapped_only_when_both)


def test_clean_mask_rejects_returning_the_input_itself():
    def same_object(mask, open_size=0, close_size=0):
        return cm_correct(mask, open_size, close_size) if open_size or close_size else mask

    with pytest.raises(AssertionError, match=r"(?s)both sizes 0.*returned the input mask itself.*return a copy"):
        checks.clean_mask(same_object)
    with pytest.raises(AssertionError, match=r"returned the input mask itself \(or a view of it\)"):
        checks.clean_mask(lambda mask, open_size=0, close_size=0: cm_correct(mask, open_size, close_size)
                          if open_size or close_size else mask[:, :])


def test_clean_mask_passes_a_rect_structuring_element(capsys):
    checks.clean_mask(_cm_kernel(lambda k: cv2.getStructuringElement(cv2.MORPH_RECT, (k, k))))
    assert capsys.readouterr().out == "clean_mask: 7 cases passed\n"


# --------------------------------------------------------------------------- motion_boxes: components

def mb_components(mask, min_area=100):
    count, _, stats, _ = cv2.connectedComponentsWithStats(mask)
    return [tuple(int(v) for v in stats[i, :4]) for i in range(1, count) if stats[i, 4] > min_area]


def test_motion_boxes_explains_why_connected_components_are_not_contours():
    with pytest.raises(AssertionError, match=r"(?s)ring with a blob inside its hole.*connected components.*"
                                             r"inside the hole of\s+another one gets a box of its own"):
        checks.motion_boxes(mb_components)


# --------------------------------------------------------------------------- three_frame_mask

def tf_with_earlier_exercises(gray0, gray1, gray2, thresh=30):
    """Built on the student's frame_difference and threshold_mask (the check's stand-ins)."""
    before = threshold_mask(frame_difference(gray0, gray1), thresh)  # noqa: F821
    after = threshold_mask(frame_difference(gray1, gray2), thresh)  # noqa: F821
    return before & after


def tf_opencv(gray0, gray1, gray2, thresh=30):
    both = np.minimum(cv2.absdiff(gray0, gray1), cv2.absdiff(gray1, gray2))
    return np.where(both > thresh, 255, 0).astype(np.uint8)


def _tf(combine):
    def three_frame_mask(gray0, gray1, gray2, thresh=30):
        d = [np.abs(b.astype(np.int16) - a).astype(np.uint8) for a, b in ((gray0, gray1), (gray1, gray2), (gray0, gray2))]
        return combine(*d, thresh)
    return three_frame_mask


def _mask(d, t):
    return np.where(d > t, 255, 0).astype(np.uint8)


TF_WRONG = {
    "OR of the masks": (_tf(lambda a, b, c, t: _mask(a, t) | _mask(b, t)), r"union \(OR\).*ghosts"),
    "gray0 against gray2": (_tf(lambda a, b, c, t: _mask(a, t) & _mask(c, t)), r"compared gray0 with gray2"),
    "only the outer difference": (_tf(lambda a, b, c, t: _mask(c, t)), r"compared gray0 with gray2"),
    "one two-frame mask": (_tf(lambda a, b, c, t: _mask(b, t)), r"one two-frame mask only"),
    "mean of the differences": (_tf(lambda a, b, c, t: _mask((a.astype(float) + b) / 2, t)), r"sum or the mean"),
    "product of the masks": (_tf(lambda a, b, c, t: _mask(a, t) * _mask(b, t)), r"255 times 255 wraps around to 1"),
    "0/1 logical_and": (_tf(lambda a, b, c, t: np.logical_and(a > t, b > t).astype(np.uint8)), r"holds 0 and 1"),
    "bool mask": (_tf(lambda a, b, c, t: (a > t) & (b > t)), r"your mask is bool .*and your mask holds 0 and 1"),
    "int64 0/1 mask": (_tf(lambda a, b, c, t: ((a > t) & (b > t)).astype(np.int64)),
                       r"dtype int64\n.*Hint: your mask is int64 \(a mask is uint8, as OpenCV needs\), and your mask holds 0"),
    "int64 0/255 mask": (_tf(lambda a, b, c, t: np.minimum(_mask(a, t), _mask(b, t)).astype(np.int64)),
                         r"dtype is int64.*OpenCV"),
}


def test_three_frame_mask_passes_correct_implementations(capsys):
    assert checks.three_frame_mask(tf_with_earlier_exercises) == 7
    assert capsys.readouterr().out == "three_frame_mask: 7 cases passed\n"
    checks.three_frame_mask(tf_opencv)
    assert capsys.readouterr().out == "three_frame_mask: 7 cases passed\n"


@pytest.mark.parametrize("name", TF_WRONG)
def test_three_frame_mask_rejects(name):
    wrong, hint = TF_WRONG[name]
    with pytest.raises(AssertionError, match=hint):
        checks.three_frame_mask(wrong)


def test_three_frame_mask_is_not_blamed_for_a_wrong_frame_difference(capsys):
    namespace = {"np": np, "frame_difference": lambda a, b: b - a}  # the student's wraparound bug
    exec(
        "def three_frame_mask(gray0, gray1, gray2, thresh=30):\n"
        "    m1 = threshold_mask(frame_difference(gray0, gray1), thresh)\n"
        "    return np.minimum(m1, threshold_mask(frame_difference(gray1, gray2), thresh))\n", namespace)
    namespace["threshold_mask"] = lambda d, thresh=30: None  # unfinished
    checks.three_frame_mask(namespace["three_frame_mask"])
    assert capsys.readouterr().out == "three_frame_mask: 7 cases passed\n"


def test_three_frame_mask_rejects_the_reference_model():
    from motionlab import differencing

    with pytest.raises(AssertionError, match=r"calls motionlab\.differencing\.three_frame_mask"):
        checks.three_frame_mask(lambda g0, g1, g2, thresh=30: differencing.three_frame_mask(g0, g1, g2, thresh))


# --------------------------------------------------------------------------- running_average_step

def ra_where(background, gray, alpha=0.05, thresh=10, selective=False):
    mask = threshold_mask(np.abs(gray - background), thresh)  # noqa: F821 - the check's stand-in
    blended = (1 - alpha) * background + alpha * gray
    return mask, np.where((mask == 0) | (not selective), blended, background)


def ra_indexing(background, gray, alpha=0.05, thresh=10, selective=False):
    frame = gray.astype(np.float64)
    mask = np.zeros(gray.shape, np.uint8)
    mask[np.abs(frame - background) > thresh] = 255
    new = background.astype(np.float64)  # a copy
    update = mask == 0 if selective else np.ones(gray.shape, bool)
    new[update] += alpha * (frame[update] - new[update])
    return mask, new


def _ra(weights="right", where="right", compare_with="old", cast=None, swap=False):
    def running_average_step(background, gray, alpha=0.05, thresh=10, selective=False):
        frame = gray.astype(np.float64)
        moved = (1 - alpha) * background + alpha * frame if weights == "right" else alpha * background + (1 - alpha) * frame
        against = background if compare_with == "old" else moved
        mask = np.where(np.abs(frame - against) > thresh, 255, 0).astype(np.uint8)
        update = {"right": (mask == 0) | (not selective), "everywhere": np.ones(mask.shape, bool),
                  "moving": mask > 0, "always selective": mask == 0}[where]
        new = np.where(update, moved, background)
        if cast:
            new = new.astype(cast)
        return (new, mask) if swap else (mask, new)
    return running_average_step


def ra_in_place(background, gray, alpha=0.05, thresh=10, selective=False):
    mask, new = ra_indexing(background, gray, alpha, thresh, selective)
    background[...] = new
    return mask, background


RA_WRONG = {
    "weights swapped": (_ra(weights="swapped"), r"weights are swapped"),
    "selective ignored": (_ra(where="everywhere"), r"with selective set, only the still pixels"),
    "always selective": (_ra(where="always selective"), r"whatever the selective argument"),
    "moving pixels updated": (_ra(where="moving"), r"you updated the moving pixels"),
    "compared after the update": (_ra(compare_with="new"), r"after its update"),
    "uint8 background": (_ra(cast=np.uint8), r"background is uint8"),
    "rounded float background": (lambda *a, **k: (lambda m, b: (m, np.round(b)))(*_ra()(*a, **k)),
                                 r"background holds whole numbers only: it was rounded"),
    "a trip through uint8": (lambda *a, **k: (lambda m, b: (m, b.astype(np.uint8).astype(np.float64)))(*_ra()(*a, **k)),
                             r"background holds whole numbers only"),
    "results swapped": (_ra(swap=True), r"wrong order: return \(mask, background\)"),
    "background modified in place": (ra_in_place, r"modified its argument 1, `background`"),
    "cv2.accumulateWeighted": (lambda b, g, alpha=0.05, thresh=10, selective=False:
                               (ra_indexing(b, g, alpha, thresh, selective)[0],
                                cv2.accumulateWeighted(g.astype(np.float64), b.copy(), alpha)),
                               r"calls cv2\.accumulateWeighted"),
}


def test_running_average_step_passes_correct_implementations(capsys):
    assert checks.running_average_step(ra_where) == 7
    assert capsys.readouterr().out == "running_average_step: 7 cases passed\n"
    checks.running_average_step(ra_indexing)
    assert capsys.readouterr().out == "running_average_step: 7 cases passed\n"


@pytest.mark.parametrize("name", RA_WRONG)
def test_running_average_step_rejects(name):
    wrong, hint = RA_WRONG[name]
    with pytest.raises(AssertionError, match=hint):
        checks.running_average_step(wrong)


# --------------------------------------------------------------------------- annotate_motion

def am_for_loop(frames, thresh=30, min_area=100, blur=0, close_size=0):
    """The notes' loop fixed, built on the earlier exercises (the check's stand-ins)."""
    results, previous = [], None
    for frame in frames:
        gray = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
        if blur:
            gray = cv2.GaussianBlur(gray, (blur, blur), 0)
        if previous is not None:
            mask = clean_mask(threshold_mask(frame_difference(previous, gray), thresh),  # noqa: F821
                              close_size=close_size)
            boxes = motion_boxes(mask, min_area)  # noqa: F821
            picture = frame.copy()
            for x, y, w, h in boxes:
                cv2.rectangle(picture, (x, y), (x + w - 1, y + h - 1), (0, 255, 0), 2)
            results.append((boxes, picture))
        previous = gray
    return results


def am_next_none(frames, thresh=30, min_area=100, blur=0, close_size=0):
    """Another route: next(frames, None), OpenCV for every step, viz.draw_boxes for the copy."""
    from motionlab import viz

    frames = iter(frames)
    first = next(frames, None)

    def gray_of(frame):
        gray = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
        return cv2.GaussianBlur(gray, (blur, blur), 0) if blur else gray

    out, previous = [], None if first is None else gray_of(first)
    while previous is not None:
        frame = next(frames, None)
        if frame is None:
            break
        gray = gray_of(frame)
        mask = cv2.threshold(cv2.absdiff(previous, gray), thresh, 255, cv2.THRESH_BINARY)[1]
        if close_size:
            mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, np.ones((close_size, close_size), np.uint8))
        contours = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)[-2]
        boxes = [cv2.boundingRect(c) for c in contours if cv2.contourArea(c) > min_area]
        out.append((boxes, viz.draw_boxes(frame, boxes, thickness=2)))
        previous = gray
    return out


def am_listed(frames, thresh=30, min_area=100, blur=0, close_size=0):
    """Right results, but the whole stream is held in memory first, then indexed."""
    frames = list(frames)
    grays = [cv2.cvtColor(f, cv2.COLOR_BGR2GRAY) for f in frames]
    grays = [cv2.GaussianBlur(g, (blur, blur), 0) if blur else g for g in grays]
    results = []
    for k in range(1, len(frames)):
        mask = clean_mask(threshold_mask(frame_difference(grays[k - 1], grays[k]), thresh),  # noqa: F821
                          close_size=close_size)
        boxes = motion_boxes(mask, min_area)  # noqa: F821
        results.append((boxes, viz_draw_boxes(frames[k], boxes)))
    return results


def am_notes_drawing_on_frame2(frames, thresh=30, min_area=100, blur=0, close_size=0):
    frames = iter(frames)
    frame1, out = next(frames, None), []
    for frame2 in frames:
        diff = cv2.absdiff(cv2.cvtColor(frame1, cv2.COLOR_BGR2GRAY), cv2.cvtColor(frame2, cv2.COLOR_BGR2GRAY))
        mask = cv2.threshold(diff, thresh, 255, cv2.THRESH_BINARY)[1]
        boxes = motion_boxes(mask, min_area)  # noqa: F821
        for x, y, w, h in boxes:
            cv2.rectangle(frame2, (x, y), (x + w, y + h), (0, 255, 0), 2)
        out.append((boxes, frame2))
        frame1 = frame2
    return out


def am_corner_outside(frames, thresh=30, min_area=100, blur=0, close_size=0):
    """The notes' corners, (x + w, y + h): each outline one pixel too large (OpenCV's pt2 is inclusive)."""
    results, previous = [], None
    for frame in frames:
        gray = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
        gray = cv2.GaussianBlur(gray, (blur, blur), 0) if blur else gray
        if previous is not None:
            boxes = motion_boxes(clean_mask(threshold_mask(frame_difference(previous, gray), thresh),  # noqa: F821
                                            close_size=close_size), min_area)  # noqa: F821
            picture = frame.copy()
            for x, y, w, h in boxes:
                cv2.rectangle(picture, (x, y), (x + w, y + h), (0, 255, 0), 2)
            results.append((boxes, picture))
        previous = gray
    return results


def viz_draw_boxes(frame, boxes):
    from motionlab import viz

    return viz.draw_boxes(frame, boxes)


def _frames_undrawn(frames, *options):
    frames = list(frames)
    return [(boxes, frame.copy()) for (boxes, _), frame in zip(_am_pairs(frames, *options), frames[1:])]


def am_next_first(frames, thresh=30, min_area=100, blur=0, close_size=0):
    """Right, except that next() on an empty stream raises StopIteration."""
    frames = iter(frames)
    first = next(frames)
    return am_next_none(itertools.chain([first], frames), thresh, min_area, blur, close_size)


def _am_edit(edit):
    def annotate_motion(frames, thresh=30, min_area=100, blur=0, close_size=0):
        return edit(frames, thresh, min_area, blur, close_size)
    return annotate_motion


def _am_pairs(frames, thresh, min_area, blur, close_size, *, first=False, disjoint=False, use_blur=True,
              include_first=False, blur_first=True, thickness=2, colour=(0, 255, 0)):
    frames = list(frames)
    grays = [cv2.cvtColor(f, cv2.COLOR_BGR2GRAY) for f in frames]
    if blur and use_blur:
        grays = [cv2.GaussianBlur(g, (blur, blur), 0) if k or blur_first else g for k, g in enumerate(grays)]
    pairs = [(0 if first else k - 1, k) for k in range(1, len(grays), 2 if disjoint else 1)]
    out = [([], frames[0].copy())] if include_first and frames else []
    for a, b in pairs:
        mask = cv2.threshold(cv2.absdiff(grays[a], grays[b]), thresh, 255, cv2.THRESH_BINARY)[1]
        if close_size:
            mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, np.ones((close_size, close_size), np.uint8))
        contours = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)[-2]
        boxes = [cv2.boundingRect(c) for c in contours if cv2.contourArea(c) > min_area]
        picture = frames[b].copy()
        for x, y, w, h in boxes:
            cv2.rectangle(picture, (x, y), (x + w - 1, y + h - 1), colour, thickness)
        out.append((boxes, picture))
    return out


AM_WRONG = {
    "the notes' loop, drawing on frame2": (am_notes_drawing_on_frame2, r"draws the boxes into the stream's own frame"),
    "next() on an empty stream": (am_next_first, r"fewer than two frames makes it fail \(StopIteration\)"),
    "indexing the stream": (lambda frames, *a, **k: am_for_loop([frames[0]]), r"no len\(\) and no indexing"),
    "len() of the stream": (lambda frames, *a, **k: am_for_loop(frames) if len(frames) else [],
                            r"no len\(\) and no indexing"),
    "a result for the first frame": (_am_edit(lambda f, *o: _am_pairs(f, *o, include_first=True)),
                                     r"a result for the first frame too"),
    "the last frame dropped": (_am_edit(lambda f, *o: _am_pairs(f, *o)[:-1]), r"the last frame counts too"),
    "always against the first frame": (_am_edit(lambda f, *o: _am_pairs(f, *o, first=True)),
                                       r"compared with the first one"),
    "frames read two at a time": (_am_edit(lambda f, *o: _am_pairs(f, *o, disjoint=True)), r"two at a time"),
    "blur ignored": (_am_edit(lambda f, *o: _am_pairs(f, *o, use_blur=False)), r"ignores its argument\(s\) blur:"),
    "boxes not drawn": (_am_edit(_frames_undrawn), r"shows none of the"),
    "outlines 1 px thick": (_am_edit(lambda f, *o: _am_pairs(f, *o, thickness=1)),
                            r"outlines are thinner than asked \(\d+ pixels drawn, where outlines 2 px thick take \d+\)"),
    "the first frame not blurred": (_am_edit(lambda f, *o: _am_pairs(f, *o, blur_first=False)),
                                    r"first frame was not blurred"),
    "the whole stream in a list": (am_listed, r"read 5 frames before its difference number 1.*a list of all its frames"),
    "the notes' corners (x + w, y + h)": (am_corner_outside, r"one pixel too large: OpenCV's second corner is inclusive"),
    "the reference": (lambda frames, *a, **k: __import__("motionlab").differencing.annotate_motion(frames, *a, **k),
                      r"calls motionlab\.differencing\.annotate_motion"),
}


def test_annotate_motion_passes_correct_implementations(capsys):
    assert checks.annotate_motion(am_for_loop) == 6
    assert capsys.readouterr().out == "annotate_motion: 6 cases passed\n"
    checks.annotate_motion(am_next_none)
    assert capsys.readouterr().out == "annotate_motion: 6 cases passed\n"


@pytest.mark.parametrize("name", AM_WRONG)
def test_annotate_motion_rejects(name):
    wrong, hint = AM_WRONG[name]
    with pytest.raises(AssertionError, match=hint):
        checks.annotate_motion(wrong)


def test_annotate_motion_names_outlines_of_another_colour():
    """Red outlines draw the same pixels as green ones (so the demo cell's count cannot show them): the check can."""
    red = _am_edit(lambda f, *o: _am_pairs(f, *o, colour=(0, 0, 255)))
    with pytest.raises(AssertionError, match=r"differs at \(x=\d+, y=\d+\), BGR \(0, 0, 255\), from the frame with "
                                             r"its boxes drawn as the docstring asks: pure green"):
        checks.annotate_motion(red)


def test_annotate_motion_names_an_unfinished_earlier_exercise():
    namespace = {}
    exec("def annotate_motion(frames, thresh=30, min_area=100, blur=0, close_size=0):\n"
         "    return [([], helper(f)) for f in frames]\n"
         "def helper(frame):\n"
         "    raise NotImplementedError()\n", namespace)
    with pytest.raises(AssertionError, match=r"your annotate_motion calls helper"):
        checks.annotate_motion(namespace["annotate_motion"])


# --------------------------------------------------------------------------- detection_counts

def _iou(a, b):
    w = min(a[0] + a[2], b[0] + b[2]) - max(a[0], b[0])
    h = min(a[1] + a[3], b[1] + b[3]) - max(a[1], b[1])
    inter = max(w, 0) * max(h, 0)
    return inter / (a[2] * a[3] + b[2] * b[3] - inter)


def dc_greedy(detected, true_boxes, iou_threshold=0.5):
    pairs = sorted(((_iou(d, t), i, j) for i, d in enumerate(detected) for j, t in enumerate(true_boxes)), reverse=True)
    used_d, used_t = set(), set()
    for value, i, j in pairs:
        if value >= iou_threshold and i not in used_d and j not in used_t:
            used_d.add(i)
            used_t.add(j)
    return len(used_d), len(detected) - len(used_d), len(true_boxes) - len(used_d)


def dc_hungarian(detected, true_boxes, iou_threshold=0.5):
    """Another route: the optimal assignment (SciPy), then the threshold."""
    from scipy.optimize import linear_sum_assignment

    if not len(detected) or not len(true_boxes):
        return 0, len(detected), len(true_boxes)
    iou = np.array([[_iou(d, t) for t in true_boxes] for d in detected])
    rows, cols = linear_sum_assignment(iou, maximize=True)
    tp = int(np.sum(iou[rows, cols] >= iou_threshold))
    return tp, len(detected) - tp, len(true_boxes) - tp


def _dc_wrong(iou=_iou, keep=lambda v, t: v >= t, one_to_one=True, finish=lambda tp, fp, fn: (tp, fp, fn)):
    def detection_counts(detected, true_boxes, iou_threshold=0.5):
        pairs = sorted(((iou(d, t), i, j) for i, d in enumerate(detected) for j, t in enumerate(true_boxes)),
                       reverse=True)
        used_d, used_t = set(), set()
        for value, i, j in pairs:
            if keep(value, iou_threshold) and i not in used_d and (j not in used_t or not one_to_one):
                used_d.add(i)
                used_t.add(j)
        tp = len(used_d)
        return finish(tp, len(detected) - tp, max(len(true_boxes) - tp, 0))
    return detection_counts


def _dc_in_turn(best):
    """Each detection in list order takes a free true box: the first over the threshold, or its best."""
    def detection_counts(detected, true_boxes, iou_threshold=0.5):
        used = set()
        for d in detected:
            free = [j for j, t in enumerate(true_boxes) if j not in used and _iou(d, t) >= iou_threshold]
            if free:
                used.add(max(free, key=lambda j: _iou(d, true_boxes[j])) if best else free[0])
        return len(used), len(detected) - len(used), len(true_boxes) - len(used)
    return detection_counts


def _iou_unclipped(a, b):
    w = min(a[0] + a[2], b[0] + b[2]) - max(a[0], b[0])
    h = min(a[1] + a[3], b[1] + b[3]) - max(a[1], b[1])
    return w * h / (a[2] * a[3] + b[2] * b[3] - w * h)


def _iou_no_minus(a, b):
    w = min(a[0] + a[2], b[0] + b[2]) - max(a[0], b[0])
    h = min(a[1] + a[3], b[1] + b[3]) - max(a[1], b[1])
    return max(w, 0) * max(h, 0) / (a[2] * a[3] + b[2] * b[3])


def _iou_inclusive(a, b):
    w = min(a[0] + a[2] - 1, b[0] + b[2] - 1) - max(a[0], b[0])
    h = min(a[1] + a[3] - 1, b[1] + b[3] - 1) - max(a[1], b[1])
    inter = max(w, 0) * max(h, 0)
    return inter / (a[2] * a[3] + b[2] * b[3] - inter)


def dc_true_boxes_touched(detected, true_boxes, iou_threshold=0.5):
    """The student's report: tp = the true boxes that some detection overlaps enough (not one to one)."""
    tp = sum(any(_iou(d, t) >= iou_threshold for d in detected) for t in true_boxes)
    return tp, max(len(detected) - tp, 0), len(true_boxes) - tp


DC_WRONG = {
    "not one to one": (_dc_wrong(one_to_one=False), r"matched by two detections: matching is one to one"),
    "overlap not clipped": (_dc_wrong(iou=_iou_unclipped), r"Clip each overlap length at 0"),
    "union without the intersection": (_dc_wrong(iou=_iou_no_minus), r"counts the intersection twice"),
    "inclusive corners": (_dc_wrong(iou=_iou_inclusive), r"one pixel too short"),
    "> in place of >=": (_dc_wrong(keep=lambda v, t: v > t), r"exactly iou_threshold was not counted"),
    "first free true box": (_dc_in_turn(best=False), r"(?s)detection 0 overlaps true box 0 a little.*took the "
                                                     r"first free true box.*ranks all"),
    "best free true box in turn": (_dc_in_turn(best=True), r"(?s)better still.*took its best free true box"),
    "optimal (Hungarian) matching": (dc_hungarian, r"(?s)greedy takes detection 0.*Hungarian method.*not the one "
                                                   r"asked for"),
    "true boxes touched, not pairs": (dc_true_boxes_touched, r"(?s)both true boxes.*one detection was counted "
                                                             r"for two true boxes"),
    "fp and fn swapped": (_dc_wrong(finish=lambda tp, fp, fn: (tp, fn, fp)), r"fp and fn are swapped"),
    "rates": (_dc_wrong(finish=lambda tp, fp, fn: (tp / max(tp + fp, 1), tp / max(tp + fn, 1), 0)),
              r"return the counts"),
    "the library": (lambda d, t, iou_threshold=0.5: __import__("motionlab").differencing.detection_counts(d, t),
                    r"calls motionlab\.differencing\.detection_counts"),
}


def test_detection_counts_passes_greedy_matching(capsys):
    assert checks.detection_counts(dc_greedy) == 14
    assert capsys.readouterr().out == "detection_counts: 14 cases passed\n"



@pytest.mark.parametrize("name", DC_WRONG)
def test_detection_counts_rejects(name):
    wrong, hint = DC_WRONG[name]
    with pytest.raises(AssertionError, match=hint):
        checks.detection_counts(wrong)


# --------------------------------------------------------------------------- choose_threshold (design)

def ct_course(static1, static2):
    """The course's choice: k = 3.2 times the noise of the difference, sigma * sqrt(2)."""
    return 3.2 * np.std(static2.astype(np.float64) - static1)


def _ct_multiple(k, *, of="difference"):
    """T = k standard deviations of the difference of the two static frames, or of one frame's noise
    estimated from it (the difference's spread over sqrt(2)), times sqrt(2): the same rule, written twice."""
    def choose(s1, s2):
        spread = np.std(s2.astype(np.float64) - s1)
        return k * spread if of == "difference" else k * (spread / np.sqrt(2)) * np.sqrt(2)
    return choose


# Reasonable designs: each must pass on every seed.
CT_SOUND = {f"{k} x the difference's spread": _ct_multiple(k) for k in (2.5, 3.0, 3.5, 4.0, 4.5)}
CT_SOUND.update({f"{k} x one frame's sigma x sqrt(2)": _ct_multiple(k, of="frame") for k in (2.5, 3.0, 4.5)})
CT_SOUND["3 sqrt(2) x the difference's spread"] = _ct_multiple(3 * np.sqrt(2))
# The student's report: T = the largest static difference. A max-noise rule: on the check's 40 x 160
# region of Gaussian noise the largest of 6,400 differences is about 3.8 of their spreads (sqrt(2 ln n)),
# inside the sound range above, so it is right to pass: it keeps false alarms near 1/n and the recall.
# Its T grows with the region's size and follows a single outlier, which Gaussian noise does not have.
CT_SOUND["the largest static difference"] = lambda s1, s2: float(np.abs(s2.astype(float) - s1).max())

CT_WRONG = {
    "the notes' constant 30": (lambda s1, s2: 30, r"same for every camera"),
    "a constant 10": (lambda s1, s2: 10.0, r"same for every camera"),
    "the spread of one frame": (lambda s1, s2: 3 * np.std(s1), r"does not grow in proportion.*texture"),
    "2 sigma, the sqrt(2) forgotten": (lambda s1, s2: 2 * np.std(s2.astype(float) - s1) / np.sqrt(2),
                                       r"follows the noise but is too low: your T is about 1\.4 standard deviations"),
    "1.5 noise deviations of the difference": (lambda s1, s2: 1.5 * np.std(s2.astype(float) - s1),
                                               r"follows the noise but is too low: your T is about 1\.5 standard"),
    "7 noise deviations of the difference": (lambda s1, s2: 7 * np.std(s2.astype(float) - s1),
                                             r"follows the noise but is too high"),
}


def design_margins(choose, seed) -> tuple[float, float]:
    """The smallest distance to each bound on any of the three clips: (recall above its minimum,
    false-alarm rate below its maximum)."""
    from motionlab.checks import differencing as unit

    recall_margin, false_margin = [], []
    for _, frames, changed, static in unit.design_clips(seed):
        recall, false_alarms = unit.design_scores(float(choose(*static)), frames, changed)
        recall_margin.append(recall - unit.DESIGN_MIN_RECALL)
        false_margin.append(unit.DESIGN_MAX_FALSE_ALARMS - false_alarms)
    return min(recall_margin), min(false_margin)


def test_choose_threshold_passes_the_course_choice_on_20_seeds_with_margin(capsys):
    margins = np.array([design_margins(ct_course, seed) for seed in range(20)])
    with capsys.disabled():
        print(f"\nchoose_threshold, the course's k = 3.2: worst margin over 20 seeds: recall "
              f"{margins[:, 0].min():+.3f} above its bound, false alarms {margins[:, 1].min():+.4f} below theirs")
    assert margins[:, 0].min() > 0.1 and margins[:, 1].min() > 0.03, margins
    for seed in range(20):
        assert checks.choose_threshold(ct_course, seed=seed) == 3
    out = capsys.readouterr().out
    assert out.count("choose_threshold: recall and false alarms within bounds on 3 unseen clips") == 20


@pytest.mark.parametrize("name", CT_SOUND)
def test_choose_threshold_passes_every_sound_design_on_20_seeds(name, capsys):
    """Any k from about 2.5 to 4.5 on the noise of the difference passes every time, not only sometimes."""
    margins = np.array([design_margins(CT_SOUND[name], seed) for seed in range(20)])
    with capsys.disabled():
        print(f"\nchoose_threshold, {name}: worst margin over 20 seeds: recall {margins[:, 0].min():+.3f}, "
              f"false alarms {margins[:, 1].min():+.4f}")
    assert margins.min() > 0, margins
    for seed in range(20):
        checks.choose_threshold(CT_SOUND[name], seed=seed)


@pytest.mark.parametrize("name", CT_WRONG)
def test_choose_threshold_fails_every_bad_design_on_20_seeds(name):
    wrong, _ = CT_WRONG[name]
    for seed in range(20):
        with pytest.raises(AssertionError):
            checks.choose_threshold(wrong, seed=seed)


@pytest.mark.parametrize("constant", [4, 8, 12, 16, 20, 25, 30, 40])
def test_choose_threshold_fails_every_constant(constant):
    for seed in range(20):
        with pytest.raises(AssertionError, match=r"same for every camera"):
            checks.choose_threshold(lambda s1, s2: constant, seed=seed)


def test_choose_threshold_draws_new_clips_by_default():
    from motionlab.checks import differencing as unit

    seen = []
    checks.choose_threshold(lambda s1, s2: seen.append(s1.copy()) or ct_course(s1, s2))
    checks.choose_threshold(lambda s1, s2: seen.append(s1.copy()) or ct_course(s1, s2))
    assert not np.array_equal(seen[0], seen[3])
    sigma_seen = [c[0] for c in unit.design_clips(1)]
    assert all(low <= s <= high for s, (low, high) in zip(sigma_seen, unit.DESIGN_NOISE_RANGES))


@pytest.mark.parametrize("name", CT_WRONG)
def test_choose_threshold_rejects(name):
    wrong, hint = CT_WRONG[name]
    for seed in (0, 1, 2):
        with pytest.raises(AssertionError, match=hint):
            checks.choose_threshold(wrong, seed=seed)


def test_choose_threshold_hint_agrees_with_the_failures():
    """A hint never calls T too high where every failure says it is too low (or the reverse), and the
    noise in the messages is named as each frame's."""
    for name, (wrong, _) in CT_WRONG.items():
        for seed in (0, 1, 2):
            with pytest.raises(AssertionError) as raised:
                checks.choose_threshold(wrong, seed=seed)
            problems, _, hint = str(raised.value).partition("Hint:")
            assert "in each frame" in problems, name
            if "too high for this camera" not in problems:
                assert "too high" not in hint, (name, str(raised.value))
            if "too low for this camera" not in problems:
                assert "too low" not in hint, (name, str(raised.value))


def test_choose_threshold_clips_truth_is_where_the_clean_frames_differ():
    """Without noise, the pixels the truth calls unchanged do not change at all, and the clips
    have enough changed pixels to measure a recall on."""
    from motionlab.checks import differencing as unit

    rng = np.random.default_rng(3)
    frames, changed, _ = unit.design_clip(rng, 0.0)
    for (before, after), truth in zip(zip(frames, frames[1:]), changed):
        difference = np.abs(after.astype(int) - before)
        assert np.all(difference[~truth] == 0)
        assert np.count_nonzero(truth) > 100


def test_choose_threshold_refuses_what_is_not_a_number():
    with pytest.raises(AssertionError, match=r"expected one number, the threshold T"):
        checks.choose_threshold(lambda s1, s2: np.array([1.0, 2.0]), seed=0)
    with pytest.raises(AssertionError, match=r"not implemented yet"):
        checks.choose_threshold(lambda s1, s2: (_ for _ in ()).throw(NotImplementedError()), seed=0)


# --------------------------------------------------------------------------- annotate_motion (debug)

def am_the_notes(frames, thresh=30, min_area=100, blur=0, close_size=0):
    """The student's starter: the notes' listing on a stream, as the notebook gives it."""
    frames = iter(frames)
    results = []
    frame1 = next(frames, None)
    frame2 = next(frames, None)
    while True:
        gray1 = cv2.cvtColor(frame1, cv2.COLOR_BGR2GRAY)
        gray2 = cv2.cvtColor(frame2, cv2.COLOR_BGR2GRAY)
        diff = cv2.absdiff(gray1, gray2)
        _, threshold = cv2.threshold(diff, 30, 255, cv2.THRESH_BINARY)
        cv2.imshow("Motion Detection", threshold)
        frame1 = frame2
        frame2 = next(frames, None)
        if cv2.waitKey(30) & 0xFF == 27:
            break
    cv2.destroyAllWindows()
    contours, _ = cv2.findContours(threshold, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    boxes = []
    for contour in contours:
        if cv2.contourArea(contour) > 100:
            x, y, w, h = cv2.boundingRect(contour)
            boxes.append((x, y, w, h))
            cv2.rectangle(frame2, (x, y), (x + w, y + h), (0, 255, 0), 2)
    results.append((boxes, frame2))
    return results


def test_the_starter_is_the_notebooks():
    """The starter here is the one in the solution notebook, line for line."""
    import inspect
    import json
    from pathlib import Path

    nb = json.loads((Path(__file__).resolve().parents[1] / "solutions" / "01_differential_motion.ipynb").read_text())
    cell = next("".join(c["source"]) for c in nb["cells"] if "### BEGIN STARTER" in "".join(c["source"]))
    starter = cell.split("### BEGIN STARTER\n")[1].split("    ### END STARTER")[0]
    theirs = [line.strip()[3:].split("  #")[0].strip() for line in starter.splitlines()]
    ours = [line.strip() for line in inspect.getsource(am_the_notes).splitlines()[2:]]
    assert [line for line in theirs if line] == [line for line in ours if line]


def test_annotate_motion_names_and_counts_every_defect_of_the_starter():
    """The student's report: the starter, with seven defects, was said to have two (the probe
    stopped at the end of the stream). Pressing Esc at the last frame reaches the others."""
    with pytest.raises(AssertionError) as failure:
        checks.annotate_motion(am_the_notes)
    message = str(failure.value)
    assert "7 of the notes' defects are still in it" in message, message
    for defect in (r"cv2\.imshow and cv2\.waitKey", r"does not stop when the frames run out",
                   r"into the stream's own frame", r"OpenCV 3", r"finds boxes only once, after the loop",
                   r"one pixel too large", r"ignores its argument\(s\) thresh and min_area and blur and close_size:"):
        assert re.search(defect, message), defect


ALL_FIXES = ("window", "end", "once", "drawn", "opencv3", "corner", "thresh", "min_area", "blur", "close_size")


def _fixing(*fixed):
    """The notes' listing with some defects fixed (the others left), as a student goes."""
    def annotate_motion(frames, thresh=30, min_area=100, blur=0, close_size=0):
        def _boxes_drawn(threshold, frame, min_area, fixed):
            # Defined here, so that it sees the cv2 that the check's probes put in the loop's globals.
            found = cv2.findContours(threshold, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
            if "opencv3" in fixed:
                contours = found[-2]
            else:
                contours, _ = found
            picture = frame.copy() if "drawn" in fixed else frame
            boxes = [cv2.boundingRect(c) for c in contours if cv2.contourArea(c) > min_area]
            last = 1 if "corner" in fixed else 0  # OpenCV's second corner is inclusive
            for x, y, w, h in boxes:
                cv2.rectangle(picture, (x, y), (x + w - last, y + h - last), (0, 255, 0), 2)
            return boxes, picture

        results, previous = [], None
        use_t = thresh if "thresh" in fixed else 30
        use_a = min_area if "min_area" in fixed else 100
        frames = iter(frames)
        threshold = frame = None
        while True:
            frame = next(frames, None)
            if frame is None and "end" in fixed:
                break
            gray = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
            if blur and "blur" in fixed:
                gray = cv2.GaussianBlur(gray, (blur, blur), 0)
            if previous is not None:
                threshold = cv2.threshold(cv2.absdiff(previous, gray), use_t, 255, cv2.THRESH_BINARY)[1]
                if close_size and "close_size" in fixed:
                    square = np.ones((close_size,) * 2, np.uint8)
                    threshold = cv2.erode(cv2.dilate(threshold, square), square)
                if "window" not in fixed:
                    cv2.imshow("Motion Detection", threshold)
                if "once" in fixed:
                    results.append(_boxes_drawn(threshold, frame, use_a, fixed))
            previous = gray
            last = frame
        if "once" not in fixed and threshold is not None:
            results.append(_boxes_drawn(threshold, last, use_a, fixed))
        return results
    return annotate_motion


@pytest.mark.parametrize("left", ALL_FIXES)
def test_annotate_motion_names_the_one_defect_left(left):
    with pytest.raises(AssertionError) as failure:
        checks.annotate_motion(_fixing(*(set(ALL_FIXES) - {left})))
    message = str(failure.value)
    assert "1 of the notes' defects are still in it" in message, message
    pattern = {"window": r"cv2\.imshow", "end": r"does not stop when the frames run out",
               "once": r"finds boxes only once, after the loop \(1 result\(s\) for 5 frames\)",
               "drawn": r"draws the boxes into the stream's own frame", "opencv3": r"OpenCV 3",
               "corner": r"one pixel too large: OpenCV's second corner is inclusive",
               "thresh": r"ignores its argument\(s\) thresh:", "min_area": r"ignores its argument\(s\) min_area:",
               "blur": r"ignores its argument\(s\) blur:",
               "close_size": r"ignores its argument\(s\) close_size:"}[left]
    assert re.search(pattern, message), message


def test_annotate_motion_names_every_hard_coded_argument():
    """The student's report: 30 and 100 both hard-coded (the rest fixed) passed the old check."""
    with pytest.raises(AssertionError, match=r"ignores its argument\(s\) thresh and min_area:"):
        checks.annotate_motion(_fixing(*(set(ALL_FIXES) - {"thresh", "min_area"})))


def test_annotate_motion_passes_the_listing_with_every_defect_fixed():
    assert checks.annotate_motion(_fixing(*ALL_FIXES)) == 6


# --------------------------------------------------------------------------- the demo cells

SHORTCUTS = {"cv2.absdiff", "cv2.subtract twice", "cv2.threshold", "cv2.compare", "cv2.accumulateWeighted",
             "the reference", "the library", "background modified in place",
             "the whole stream in a list"}  # right answers reached the wrong way, or a memory fault


def _wrong_answers(catalogue):
    return {label: wrong for label, (wrong, _) in catalogue.items() if label not in SHORTCUTS}


DEMO_MISTAKES = {
    "frame_difference": _wrong_answers(FD_WRONG),
    "threshold_mask": _wrong_answers(TM_WRONG),
    "choose_threshold": _wrong_answers(CT_WRONG),
    "clean_mask": {**_wrong_answers(CM_WRONG), **_wrong_answers(CM_WRONG_ISSUE_14)},
    "motion_boxes": _wrong_answers(MB_WRONG),
    "annotate_motion": {"the notes' listing (the starter)": am_the_notes, **_wrong_answers(AM_WRONG)},
    "detection_counts": _wrong_answers(DC_WRONG),
    "three_frame_mask": _wrong_answers(TF_WRONG),
    "running_average_step": _wrong_answers(RA_WRONG),
}
