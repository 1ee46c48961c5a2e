"""Checks for unit 1, differential motion: ``frame_difference``, ``threshold_mask``,
``choose_threshold``, ``clean_mask``, ``motion_boxes``, ``annotate_motion``, ``detection_counts``,
``three_frame_mask`` and ``running_average_step``.

What each exercise may use:

- ``frame_difference`` is written with NumPy: ``cv2.absdiff`` (the function it replaces) and
  ``cv2.subtract`` are refused; ``threshold_mask`` likewise, with ``cv2.threshold``,
  ``cv2.adaptiveThreshold``, ``cv2.compare`` and ``cv2.inRange`` refused. Both refuse the
  course's reference module ``motionlab.differencing``.
- ``choose_threshold`` is a design exercise: it is judged by its outcome, not against a
  reference. Each call draws three clips the notebook never shows (a clean, an ordinary and a
  noisy camera, :func:`design_clips`); the student's function sees two frames of a static
  region of each camera, and its T must find 85% of the changed pixels of that camera's frame
  differences while marking at most 4% of the unchanged ones.
- ``clean_mask`` is built from OpenCV's erosion and dilation (``cv2.erode``, ``cv2.dilate``), so
  that the order of each pair is the student's to work out: ``cv2.morphologyEx`` and the
  ready-made openings and closings of SciPy and scikit-image are refused, as is the reference.
- ``motion_boxes`` composes OpenCV's contour functions, as the notes do:
  ``cv2.findContours``, ``cv2.contourArea`` and ``cv2.boundingRect`` are allowed (they are what
  it teaches); only the reference module ``motionlab.differencing`` is refused. A solution built
  on connected components (``cv2.connectedComponentsWithStats``) answers another question (a
  blob inside another's hole gets a box of its own; the area is a pixel count): the check says so.
- ``annotate_motion`` is a debug exercise on the notes' surveillance listing. The check first
  probes the loop for each of the listing's defects (:data:`LISTING_DEFECTS`: window calls, no
  end at the end of the video, the contour step once after the loop, boxes drawn into the
  stream's frames, OpenCV 3's findContours, each argument left at the notes' constant), with an OpenCV that records window calls and can answer as OpenCV 3 does,
  and names every defect it finds; then it compares the loop with the reference.
- ``three_frame_mask``, ``running_average_step`` and ``annotate_motion`` build on the earlier
  exercises: while they are checked, the student's ``frame_difference``, ``threshold_mask``,
  ``clean_mask`` and ``motion_boxes`` are the course's references (``stand_ins``), so a mistake
  in an earlier exercise is reported by that exercise's check. Each refuses the reference of
  what it writes (and ``cv2.accumulateWeighted`` for the running average).

The boxes are compared as a set: any order is accepted (the reference returns them in
reading order, sorted by y then x).
"""

from __future__ import annotations

import contextlib
import functools
import io
import types

import numpy as np

from ._core import Case, CasesPassed, CheckFailure, compare_arrays, describe, design_seed, run_check, with_stand_ins

__all__ = ["frame_difference", "threshold_mask", "choose_threshold", "clean_mask", "motion_boxes",
           "three_frame_mask", "running_average_step", "annotate_motion", "detection_counts"]

_REFERENCE = "motionlab.differencing"


def _reference(name):
    import motionlab.differencing as reference

    return getattr(reference, name)


def _values_equal(actual, wanted) -> bool:
    """Same shape and the same numbers, whatever the dtypes."""
    if not isinstance(actual, np.ndarray) or actual.shape != np.shape(wanted) or actual.dtype.kind not in "biuf":
        return False
    return bool(np.array_equal(actual.astype(np.float64), np.asarray(wanted, dtype=np.float64)))


# --------------------------------------------------------------------------- frame_difference

def _signed(case):
    frame1, frame2 = case.args
    return frame2.astype(np.int64) - frame1.astype(np.int64)


def _hint_fd_wraparound(actual, expected, case):
    signed = _signed(case)
    if _values_equal(actual, expected):
        return None
    if _values_equal(actual, signed % 256) or _values_equal(actual, (-signed) % 256):
        return ("uint8 wraparound: on uint8, 3 - 5 is 254, not -2. Subtract in a signed type "
                "(one that holds every difference of two 8-bit values), then come back to an 8-bit image.")
    return None


def _hint_fd_no_abs(actual, expected, case):
    signed = _signed(case)
    if _values_equal(actual, signed) or _values_equal(actual, -signed):
        return ("your result has negative values: it is the signed difference. The exercise asks for "
                "its absolute value: a pixel that got darker changed as much as one that got brighter.")
    return None


def _hint_fd_clipped(actual, expected, case):
    signed = _signed(case)
    if _values_equal(actual, np.clip(signed, 0, None)) or _values_equal(actual, np.clip(-signed, 0, None)):
        return ("negative differences became 0 (a saturating subtraction, like cv2.subtract): a pixel that "
                "gets darker is motion too. Take the absolute value of the signed difference.")
    return None


def _hint_fd_int8(actual, expected, case):
    frame1, frame2 = case.args
    if _values_equal(actual, expected) or not isinstance(actual, np.ndarray):
        return None
    with np.errstate(over="ignore"):
        a8, b8 = frame1.astype(np.int8), frame2.astype(np.int8)
        wide = np.abs(b8.astype(np.int64) - a8)           # int8 frames, difference in a wider type
        narrow = np.abs(b8 - a8).astype(np.uint8)         # int8 all the way: wraps again
    if any(_values_equal(actual, c) or _values_equal(actual, c.astype(np.uint8)) for c in (wide, narrow)):
        return ("np.int8 holds only -128..127, so pixels above 127 wrap to negative values when you convert "
                "the frames. The type must hold 0..255 and every difference of two such values.")
    return None


def _hint_fd_dtype(actual, expected, case):
    if isinstance(actual, np.ndarray) and actual.dtype != np.uint8 and _values_equal(actual, expected):
        return (f"the values are right but the dtype is {actual.dtype}: a difference image is uint8 "
                "(0..255), like the frames. Convert back after taking the absolute value.")
    return None


def frame_difference(student):
    """Check ``frame_difference(frame1, frame2) -> |frame2 - frame1|`` (uint8) against the reference."""
    rng = np.random.default_rng(1)
    base = rng.integers(20, 236, (48, 64), dtype=np.uint8)
    moved = base.copy()
    moved[10:26, 12:30] = 235
    darker = rng.integers(100, 256, (3, 4), dtype=np.uint8)
    cases = [
        Case("a random 4x5 pair", (rng.integers(0, 256, (4, 5), dtype=np.uint8),
                                   rng.integers(0, 256, (4, 5), dtype=np.uint8))),
        Case("frame2 darker than frame1 everywhere", (darker, (darker - 90).astype(np.uint8))),
        Case("frame2 brighter than frame1 everywhere", ((darker - 90).astype(np.uint8), darker)),
        Case("uint8 extremes 0 and 255", (np.array([[0, 255], [255, 0]], np.uint8),
                                          np.array([[255, 0], [255, 0]], np.uint8))),
        Case("identical frames (no motion)", (base[:5, :6].copy(), base[:5, :6].copy())),
        Case("a 1x1 pair", (np.array([[7]], np.uint8), np.array([[3]], np.uint8))),
        Case("a non-square 7x3 pair", (rng.integers(0, 256, (7, 3), dtype=np.uint8),
                                       rng.integers(0, 256, (7, 3), dtype=np.uint8))),
        Case("a 48x64 frame where a bright square appears", (base, moved)),
    ]
    return run_check("frame_difference", student, _reference("frame_difference"), cases,
                     compare=compare_arrays(),
                     hints=[_hint_fd_wraparound, _hint_fd_no_abs, _hint_fd_clipped, _hint_fd_int8, _hint_fd_dtype],
                     forbidden=["cv2.absdiff", "cv2.subtract", _REFERENCE])


# --------------------------------------------------------------------------- threshold_mask

def _thresh_of(case) -> float:
    if "thresh" in case.kwargs:
        return case.kwargs["thresh"]
    return case.args[1] if len(case.args) > 1 else 30


def _hint_tm_zero_one(actual, expected, case):
    diff, t = case.args[0], _thresh_of(case)
    if _values_equal(actual, diff > t) or _values_equal(actual, diff >= t):
        return ("your mask is 0/1 (or False/True); the mask is an 8-bit image with 255 for motion and 0 "
                "elsewhere, as cv2.threshold with THRESH_BINARY makes it.")
    return None


def _hint_tm_ge(actual, expected, case):
    diff, t = case.args[0], _thresh_of(case)
    if _values_equal(actual, 255 * (diff >= t)):
        return ("pixels exactly at the threshold came out as motion: use > (strictly greater), not >=. "
                "THRESH_BINARY keeps only the pixels above thresh.")
    return None


def _hint_tm_inverted(actual, expected, case):
    diff, t = case.args[0], _thresh_of(case)
    if _values_equal(actual, 255 * (diff <= t)) or _values_equal(actual, 255 * (diff < t)):
        return "your mask is inverted: motion (diff > thresh) must be 255 and the still background 0."
    return None


def _hint_tm_ignored_thresh(actual, expected, case):
    diff, t = case.args[0], _thresh_of(case)
    if t != 30 and _values_equal(actual, 255 * (diff > 30)):
        return f"you used 30 whatever the thresh argument; this case passes {t} as thresh. Use the parameter."
    return None


def _hint_tm_dtype(actual, expected, case):
    if isinstance(actual, np.ndarray) and actual.dtype != np.uint8 and _values_equal(actual, expected):
        return (f"the values are right but the dtype is {actual.dtype}; return uint8. "
                f"The later cells pass the mask to OpenCV (cv2.findContours, cv2.morphologyEx), which "
                f"needs an 8-bit mask and fails with an obscure error on {actual.dtype}.")
    return None


def threshold_mask(student):
    """Check ``threshold_mask(diff, thresh=30)`` (255 where diff > thresh, uint8) against the reference."""
    rng = np.random.default_rng(2)
    ramp = np.arange(256, dtype=np.uint8).reshape(16, 16)
    at = np.array([[29, 30, 31], [0, 30, 255]], np.uint8)
    cases = [
        Case("a 0..255 ramp with the default thresh", (ramp,)),
        Case("values 29, 30, 31 with thresh=30", (at,), {"thresh": 30}),
        Case("a random 5x7 difference, thresh=100", (rng.integers(0, 256, (5, 7), dtype=np.uint8),), {"thresh": 100}),
        Case("thresh=10 given by position", (ramp[:3].copy(), 10)),
        Case("thresh=0: any change is motion", (np.array([[0, 1, 2], [0, 0, 9]], np.uint8),), {"thresh": 0}),
        Case("thresh=254: only 255 is motion", (ramp,), {"thresh": 254}),
        Case("an all-zero difference (no motion)", (np.zeros((4, 6), np.uint8),)),
        Case("a 1x1 difference at 31", (np.array([[31]], np.uint8),)),
        Case("a non-square 9x4 difference", (rng.integers(0, 80, (9, 4), dtype=np.uint8),)),
    ]
    return run_check("threshold_mask", student, _reference("threshold_mask"), cases,
                     compare=compare_arrays(),
                     hints=[_hint_tm_zero_one, _hint_tm_ge, _hint_tm_inverted, _hint_tm_ignored_thresh,
                            _hint_tm_dtype],
                     forbidden=["cv2.threshold", "cv2.adaptiveThreshold", "cv2.compare", "cv2.inRange",
                                _REFERENCE])


# --------------------------------------------------------------------------- choose_threshold (design)

# The noise of the three unseen clips, in gray levels: a clean camera, an ordinary one, a noisy one.
DESIGN_NOISE_RANGES = ((1.0, 2.0), (3.0, 5.0), (6.0, 8.0))
# What a threshold must reach on every clip, pixel by pixel: the share of the changed pixels it
# marks (recall), and at most this share of the unchanged pixels marked (false alarms). A rate of
# false alarms, unlike a precision, does not depend on how much of the frame the objects cover.
DESIGN_MIN_RECALL = 0.85
DESIGN_MAX_FALSE_ALARMS = 0.04
# How much an object changes the pixels it enters or leaves, in noise standard deviations.
DESIGN_CONTRAST = (8.5, 10.0)


def design_clip(rng, sigma, *, n_frames=8, size=(96, 160), texture=24.0):
    """A gray clip the notebook never shows: three objects crossing a textured, static background.

    Returns ``(frames, changed, static)``: the noisy uint8 frames; for each consecutive pair, the
    pixels whose noise-free value changed (an object arrived or left); and two noisy frames of a
    static textured region of the same camera (noise ``sigma``, Gaussian, per frame). Each object
    tints what it covers by DESIGN_CONTRAST noise standard deviations (lighter or darker), so
    every changed pixel changes by that much, and a threshold tied to the noise can find it.
    """
    import cv2

    height, width = size

    def textured(rows):
        grain = cv2.GaussianBlur(rng.normal(0.0, 1.0, (rows, width)), (0, 0), 1.5)
        return 128.0 + texture * grain / np.abs(grain).max()

    def noisy(image):
        return np.clip(np.round(image + rng.normal(0.0, sigma, image.shape)), 0, 255).astype(np.uint8)

    background = textured(height)
    objects = []
    for top, bottom in ((8, 26), (36, 54), (64, 86)):
        tint = sigma * rng.uniform(*DESIGN_CONTRAST) * (1 if rng.random() < 0.5 else -1)
        length = int(rng.integers(18, 30))
        speed = int(rng.integers(4, 7))
        start = int(rng.integers(0, width - length - speed * n_frames))
        if rng.random() < 0.5:  # leftwards
            start, speed = width - length - start - 1, -speed
        objects.append((top, bottom, tint, length, start, speed))
    clean, covered = [], []
    for k in range(n_frames):
        frame, where = background.copy(), np.zeros(size, bool)
        for top, bottom, tint, length, start, speed in objects:
            x = start + speed * k
            frame[top:bottom, x:x + length] += tint
            where[top:bottom, x:x + length] = True
        clean.append(frame)
        covered.append(where)
    changed = [after ^ before for before, after in zip(covered, covered[1:])]
    static_region = textured(40)
    return [noisy(f) for f in clean], changed, (noisy(static_region), noisy(static_region))


def design_clips(seed):
    """The three clips of one judgement: ``[(sigma, frames, changed, static), ...]``, one per camera."""
    rng = np.random.default_rng(seed)
    clips = []
    for low, high in DESIGN_NOISE_RANGES:
        sigma = rng.uniform(low, high)
        clips.append((sigma, *design_clip(rng, sigma)))
    return clips


def design_scores(threshold, frames, changed):
    """(recall, false-alarm rate) of the reference difference and mask at ``threshold``, pixel by
    pixel: the share of the changed pixels marked, and the share of the unchanged pixels marked."""
    difference, mask = _reference("frame_difference"), _reference("threshold_mask")
    tp = fp = fn = tn = 0
    for (before, after), truth in zip(zip(frames, frames[1:]), changed):
        marked = mask(difference(before, after), threshold) > 0
        tp += int(np.sum(marked & truth))
        fp += int(np.sum(marked & ~truth))
        fn += int(np.sum(~marked & truth))
        tn += int(np.sum(~marked & ~truth))
    return tp / max(tp + fn, 1), fp / max(fp + tn, 1)


def _as_threshold(value):
    """The threshold as a float, or a sentence saying why ``value`` is not one."""
    if isinstance(value, (bool, np.bool_)) or not np.isscalar(value) and np.ndim(value) != 0:
        return f"expected one number, the threshold T, got {describe(value)}"
    try:
        threshold = float(value)
    except (TypeError, ValueError):
        return f"expected one number, the threshold T, got {describe(value)}"
    if not np.isfinite(threshold):
        return f"expected a finite threshold, got {threshold}"
    return threshold


def choose_threshold(student, seed=None):
    """Judge ``choose_threshold(static1, static2) -> T`` by its outcome on three clips drawn now.

    Each clip has its own camera noise (a clean, an ordinary and a noisy camera). The student's
    function sees only two frames of a static region of that camera; its T is then applied to
    the clip's frame differences (the course's frame_difference and threshold_mask), and must
    reach DESIGN_MIN_RECALL and stay within DESIGN_MAX_FALSE_ALARMS on every clip. ``seed``
    fixes the clips (tests); by default they come from :func:`design_seed` (new ones on every
    call, or one set per student in the grader).
    """
    __tracebackhide__ = True  # noqa: F841
    clips = design_clips(design_seed(seed, "choose_threshold"))
    chosen = []

    def probe(static1, static2):
        # run_check calls this once per case: each case is one clip's static region.
        chosen.append(student(static1, static2))
        return 0

    cases = [Case(f"the static region of camera {k + 1}", static) for k, (_, _, _, static) in enumerate(clips)]
    with contextlib.redirect_stdout(io.StringIO()):
        run_check("choose_threshold", functools.wraps(student)(probe) if callable(student) else student,
                  lambda *args: 0, cases, compare=lambda *args: None, forbidden=[_REFERENCE])
    problems, directions = [], set()
    for k, ((sigma, frames, changed, _), value) in enumerate(zip(clips, chosen), start=1):
        threshold = _as_threshold(value)
        if isinstance(threshold, str):
            raise CheckFailure(f"choose_threshold: camera {k}: {threshold}") from None
        recall, false_alarms = design_scores(threshold, frames, changed)
        camera = f"camera {k} (noise sigma = {sigma:.1f} gray levels in each frame)"
        if recall < DESIGN_MIN_RECALL:
            directions.add("high")
            problems.append(f"{camera}: T = {threshold:.1f} finds only {recall:.0%} of the changed pixels "
                            f"(at least {DESIGN_MIN_RECALL:.0%} wanted): too high for this camera")
        if false_alarms > DESIGN_MAX_FALSE_ALARMS:
            directions.add("low")
            problems.append(f"{camera}: T = {threshold:.1f} marks {false_alarms:.1%} of the unchanged pixels (at "
                            f"most {DESIGN_MAX_FALSE_ALARMS:.1%} wanted): the noise crosses it, too low for this camera")
    if problems:
        mistake, hint = _design_hint([float(_as_threshold(v)) for v in chosen], [c[0] for c in clips], directions)
        message = "choose_threshold: on three clips you have not seen:\n  " + "\n  ".join(problems)
        failure = CheckFailure(message + (f"\n  Hint: {hint}" if hint else ""))
        failure.mistake, failure.hint = (f"choose_threshold/{mistake}" if mistake else None), hint
        raise failure from None
    print("choose_threshold: recall and false alarms within bounds on 3 unseen clips (a clean, an ordinary and a noisy camera)")
    return CasesPassed(len(clips))


def _design_hint(thresholds, sigmas, directions):
    """``(mistake identifier, hint)`` for a rejected choice, read from its T on the three cameras
    (whose noise the check knows) and from the ways it failed (``directions``: "high" where it missed
    changed pixels, "low" where the noise crossed it)."""
    if np.ptp(thresholds) < 1e-9:
        return "constant", ("your T is the same for every camera, but the noise, and so the right T, differs "
                            "from camera to camera. Measure the noise on the static region that you are given.")
    ratios = np.array(thresholds) / np.array(sigmas)
    # The multiple of the difference's noise (sigma * sqrt(2)) that the student's T amounts to.
    multiple = float(np.median(ratios)) / np.sqrt(2)
    too_low = (f"your T is about {multiple:.1f} standard deviations of the noise of a frame difference, and a "
               f"pixel of pure noise crosses that often; the unchanged pixels are most of the frame. "
               f"(The difference of two frames carries the noise of both: is that the spread you measured?)")
    if ratios.max() > 1.6 * ratios.min():
        hint = ("your T does not grow in proportion to the camera's noise. The static region is textured: the "
                "spread of one frame measures the texture as well as the noise (the texture inflates T most on "
                "the clean camera). What does the difference of its two frames contain?")
        if "low" in directions:
            hint += " And where your T failed it is too low."
        return "not-proportional", hint
    if "low" in directions:
        return "too-low", "your T follows the noise but is too low: " + too_low
    return "too-high", (f"your T follows the noise but is too high, about {multiple:.1f} standard deviations of the "
                        f"noise of a frame difference: the faintest objects change by a few of them only. Lower "
                        f"the multiple of the noise.")


# --------------------------------------------------------------------------- motion_boxes

def _normalise_boxes(value):
    """A sorted list of int 4-tuples, or a sentence saying why ``value`` is not a list of boxes."""
    if isinstance(value, np.ndarray):
        if value.size == 0:
            return []
        if value.ndim != 2 or value.shape[1] != 4:
            return f"expected a list of (x, y, w, h) boxes, got an array of shape {value.shape}"
        value = value.tolist()
    if not isinstance(value, (list, tuple)):
        return f"expected a list of (x, y, w, h) boxes, got {type(value).__name__}"
    boxes = []
    for k, box in enumerate(value):
        if isinstance(box, np.ndarray):
            box = box.tolist()
        if not isinstance(box, (list, tuple)) or len(box) != 4:
            return f"box {k} is {box!r}; each box must be 4 numbers (x, y, w, h)"
        if not all(isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_)) for v in box):
            return f"box {k} is {tuple(box)!r}; the coordinates must be integers (pixels), as cv2.boundingRect gives"
        boxes.append(tuple(int(v) for v in box))
    return sorted(boxes)


def _show(boxes, limit=6) -> str:
    more = f" and {len(boxes) - limit} more" if len(boxes) > limit else ""
    return "[" + ", ".join(str(b) for b in boxes[:limit]) + "]" + more


def _compare_boxes(actual, expected, case):
    got = _normalise_boxes(actual)
    if isinstance(got, str):
        return got
    want = sorted(tuple(b) for b in expected)
    if got == want:
        return None
    return (f"expected {len(want)} box(es) {_show(want)}, got {len(got)} box(es) {_show(got)} "
            f"(the order does not matter)")


def _min_area_of(case) -> float:
    if "min_area" in case.kwargs:
        return case.kwargs["min_area"]
    return case.args[1] if len(case.args) > 1 else 100


def _variant(case, *, retrieval: str = "RETR_EXTERNAL", rule: str = ">"):
    """The boxes a typical wrong implementation returns on this case."""
    import cv2

    mask, min_area = case.args[0], _min_area_of(case)
    contours = cv2.findContours(mask.copy(), getattr(cv2, retrieval), cv2.CHAIN_APPROX_SIMPLE)[-2]
    boxes = []
    for contour in contours:
        x, y, w, h = cv2.boundingRect(contour)
        if rule == ">":
            keep = cv2.contourArea(contour) > min_area
        elif rule == ">=":
            keep = cv2.contourArea(contour) >= min_area
        elif rule == "w*h":
            keep = w * h > min_area
        elif rule == "pixels":
            filled = np.zeros(mask.shape, np.uint8)
            cv2.drawContours(filled, [contour], -1, 1, thickness=-1)
            keep = int(filled.sum()) > min_area
        else:  # "none": min_area ignored
            keep = True
        if keep:
            boxes.append((x, y, w, h))
    return sorted(boxes)


def _hint_mb_corners(actual, expected, case):
    got = _normalise_boxes(actual)
    if isinstance(got, str) or not expected:
        return None
    for offset in (0, 1):
        corners = sorted((x, y, x + w - offset, y + h - offset) for x, y, w, h in expected)
        if got == corners:
            return ("your boxes are corners (x1, y1, x2, y2); return (x, y, w, h), the top-left corner with "
                    "the width and height, as cv2.boundingRect gives them.")
    return None


def _hint_mb_swapped(actual, expected, case):
    got = _normalise_boxes(actual)
    if isinstance(got, str) or not expected:
        return None
    if got == sorted((y, x, h, w) for x, y, w, h in expected) or got == sorted((y, x, w, h) for x, y, w, h in expected):
        return ("x and y are swapped: x is the column (horizontal) and y the row (vertical); NumPy indexes "
                "mask[y, x], but a box is (x, y, w, h).")
    return None


def _hint_mb_off_by_one(actual, expected, case):
    got = _normalise_boxes(actual)
    if isinstance(got, str) or not expected:
        return None
    if got == sorted((x, y, w - 1, h - 1) for x, y, w, h in expected):
        return ("each box is one pixel too small: a blob from column x0 to x1 is x1 - x0 + 1 pixels wide.")
    return None


def _hint_mb_internal(actual, expected, case):
    got = _normalise_boxes(actual)
    if isinstance(got, str):
        return None
    for retrieval in ("RETR_LIST", "RETR_TREE", "RETR_CCOMP"):
        if got == _variant(case, retrieval=retrieval):
            return ("you kept internal contours (the borders of holes and of blobs inside them): use "
                    "cv2.RETR_EXTERNAL, which returns outer borders only, so one object gives one box.")
    return None


def _components(mask, min_area):
    """The boxes of 8-connected components with more than min_area pixels (or all of them)."""
    import cv2

    count, _, stats, _ = cv2.connectedComponentsWithStats((mask > 0).astype(np.uint8), connectivity=8)
    rows = stats[1:count]
    boxes = [tuple(int(v) for v in row[:4]) for row in rows]
    kept = [tuple(int(v) for v in row[:4]) for row in rows if row[4] > min_area]
    return sorted(kept), sorted(boxes)


def _hint_mb_components(actual, expected, case):
    got = _normalise_boxes(actual)
    if isinstance(got, str):
        return None
    if got in _components(case.args[0], _min_area_of(case)):
        return ("your boxes are those of connected components (cv2.connectedComponentsWithStats or "
                "scipy.ndimage.label), which answer another question: a blob lying inside the hole of "
                "another one gets a box of its own, and a component's area is its pixel count. The exercise "
                "asks for the outer contours (cv2.RETR_EXTERNAL: everything inside an outer border belongs to "
                "that one object, as the inside of a hollow moving object does) and their cv2.contourArea.")
    return None


def _hint_mb_min_area_ignored(actual, expected, case):
    got = _normalise_boxes(actual)
    if isinstance(got, str):
        return None
    if got == _variant(case, rule="none"):
        return (f"small contours were kept: min_area (here {_min_area_of(case)}) was not applied. Keep a "
                f"contour only when its contour area is above min_area.")
    return None


def _hint_mb_fixed_min_area(actual, expected, case):
    got = _normalise_boxes(actual)
    if isinstance(got, str) or _min_area_of(case) == 100:
        return None
    as_if_100 = Case(case.label, (case.args[0],), {"min_area": 100})
    if got == _variant(as_if_100):
        return (f"you used 100 (the notes' value) whatever the min_area argument; this case passes "
                f"{_min_area_of(case)} as min_area. Use the parameter.")
    return None


def _hint_mb_pixels(actual, expected, case):
    got = _normalise_boxes(actual)
    if isinstance(got, str):
        return None
    if got == _variant(case, rule="w*h") or got == _variant(case, rule="pixels"):
        return ("you compared the pixel count (or w*h) with min_area; the exercise uses the contour area, "
                "cv2.contourArea, which is smaller: a filled 11x11 square has 121 pixels but "
                "contour area 100.")
    return None


def _hint_mb_ge(actual, expected, case):
    got = _normalise_boxes(actual)
    if isinstance(got, str):
        return None
    if got == _variant(case, rule=">="):
        return (f"a contour whose area is exactly min_area (here {_min_area_of(case)}) was kept: the "
                f"notes keep only the contours above it, strictly.")
    return None


def _square(mask, x, y, w, h, value=255):
    mask[y:y + h, x:x + w] = value
    return mask


def motion_boxes(student):
    """Check ``motion_boxes(mask, min_area=100)`` (boxes of external contours, area > min_area)."""
    rng = np.random.default_rng(3)
    one = _square(np.zeros((30, 40), np.uint8), 9, 6, 12, 12)
    three = _square(_square(_square(np.zeros((40, 60), np.uint8), 4, 5, 25, 10), 35, 20, 15, 18), 50, 2, 3, 3)
    ring = _square(_square(_square(np.zeros((44, 50), np.uint8), 6, 5, 36, 32), 12, 11, 24, 20, 0), 20, 17, 8, 7)
    eleven = _square(np.zeros((20, 24), np.uint8), 6, 4, 11, 11)
    thin = np.zeros((12, 16), np.uint8)
    thin[2, 3] = 255
    thin[6:11, 9] = 255
    _square(thin, 12, 1, 3, 2)
    corner = _square(_square(np.zeros((25, 35), np.uint8), 0, 0, 14, 13), 23, 15, 12, 10)
    real = np.zeros((48, 64), np.uint8)
    real[rng.random((48, 64)) > 0.985] = 255  # noise specks
    _square(real, 30, 12, 20, 14)
    real[16:22, 36:44] = 0  # a hollow interior
    cases = [
        Case("one filled 12x12 square", (one,)),
        Case("two blobs and a 3x3 speck (default min_area)", (three,)),
        Case("a ring with a blob inside its hole, min_area=20", (ring,), {"min_area": 20}),
        Case("an 11x11 square (121 pixels, contour area 100), min_area=110", (eleven,), {"min_area": 110}),
        Case("an 11x11 square (contour area exactly 100), min_area=100", (eleven, 100)),
        Case("min_area=0: a pixel, a line and a 3x2 blob", (thin,), {"min_area": 0}),
        Case("blobs touching the borders, min_area=50", (corner,), {"min_area": 50}),
        Case("an empty mask (no motion)", (np.zeros((10, 12), np.uint8),)),
        Case("a hollow object among noise specks, 48x64", (real,), {"min_area": 30}),
    ]
    return run_check("motion_boxes", student, _reference("motion_boxes"), cases,
                     compare=_compare_boxes,
                     hints=[_hint_mb_corners, _hint_mb_swapped, _hint_mb_off_by_one, _hint_mb_internal,
                            _hint_mb_ge, _hint_mb_pixels, _hint_mb_min_area_ignored, _hint_mb_fixed_min_area,
                            _hint_mb_components],
                     forbidden=[_REFERENCE])


# --------------------------------------------------------------------------- clean_mask

def _sizes(case) -> tuple[int, int]:
    return case.kwargs.get("open_size", 0), case.kwargs.get("close_size", 0)


def _morph(mask, operations) -> np.ndarray:
    """Apply ("open" | "close" | "erode" | "dilate", size) steps as OpenCV does; size 0 skips a step."""
    import cv2

    codes = {"open": cv2.MORPH_OPEN, "close": cv2.MORPH_CLOSE, "erode": cv2.MORPH_ERODE, "dilate": cv2.MORPH_DILATE}
    out = mask.copy()
    for operation, size in operations:
        if size:
            out = cv2.morphologyEx(out, codes[operation], np.ones((size, size), np.uint8))
    return out


def _morph_with(mask, operations, kernel) -> np.ndarray:
    """Like :func:`_morph`, with ``kernel(size)`` as each step's structuring element."""
    import cv2

    codes = {"open": cv2.MORPH_OPEN, "close": cv2.MORPH_CLOSE}
    out = mask.copy()
    for operation, size in operations:
        if size:
            out = cv2.morphologyEx(out, codes[operation], kernel(size))
    return out


def _hint_cm_swapped(actual, expected, case):
    opened, closed = _sizes(case)
    mask = case.args[0]
    if not _values_equal(actual, _morph(mask, [("close", opened), ("open", closed)])):
        return None
    if opened and closed:
        return ("opening and closing are swapped: open_size sets the step that removes specks (the "
                "opening), close_size the step that fills holes and gaps (the closing); yours does the "
                "reverse with each size.")
    if opened:
        return ("your opening acts as a closing: the erosion and the dilation are in the wrong order. "
                "Follow a single speck through each order: in which one does it vanish for good, and in "
                "which does it grow and then shrink back?")
    return ("your closing acts as an opening: the erosion and the dilation are in the wrong order. "
            "Follow a small hole through each order: in which one does it fill for good?")


def _hint_cm_kernel(actual, expected, case):
    import cv2

    mask = case.args[0]
    steps = [("open", _sizes(case)[0]), ("close", _sizes(case)[1])]
    for shape in (cv2.MORPH_ELLIPSE, cv2.MORPH_CROSS):
        if _values_equal(actual, _morph_with(mask, steps, lambda k: cv2.getStructuringElement(shape, (k, k)))):
            return ("your structuring element is not a full square (an ellipse or a cross, whose corners are "
                    "0): the exercise uses a size x size square of ones.")
    if _values_equal(actual, _morph_with(mask, steps, lambda k: (k, k))):
        return ("you passed the pair (size, size) where the kernel belongs: OpenCV reads it as a 2x1 array "
                "holding two numbers, a structuring element of 2 pixels. The kernel is the square itself, "
                "a size x size array of ones.")
    return None


def _hint_cm_order(actual, expected, case):
    opened, closed = _sizes(case)
    if opened and closed and _values_equal(actual, _morph(case.args[0], [("close", closed), ("open", opened)])):
        return ("you closed first and opened after: the opening must come first, so that the specks are "
                "gone before the closing could glue them to the objects.")
    return None


def _hint_cm_half(actual, expected, case):
    opened, closed = _sizes(case)
    halves = {"an erosion only, where the opening belongs: an opening is two steps, and the second gives the "
              "surviving blobs back their size": [("erode", opened), ("close", closed)],
              "a dilation only, where the closing belongs: a closing is two steps, and the second gives the "
              "grown blobs back their size": [("open", opened), ("dilate", closed)]}
    for what, steps in halves.items():
        if _values_equal(actual, _morph(case.args[0], steps)) and not _values_equal(actual, expected):
            return f"your result is {what}."
    return None


def _hint_cm_zero_size(actual, expected, case):
    mask = case.args[0]
    opened, closed = _sizes(case)
    if 0 not in (opened, closed) or not isinstance(actual, np.ndarray) or _values_equal(actual, expected):
        return None
    # cv2.morphologyEx with an empty kernel falls back to a 3x3 square.
    as_three = _morph(mask, [("open", opened or 3), ("close", closed or 3)])
    if _values_equal(actual, as_three):
        return ("a size of 0 means: skip that step. An array of ones with 0 rows is an empty kernel, and "
                "OpenCV then uses a 3x3 square instead: test each size before its step.")
    return None


def _hint_cm_scipy_border(actual, expected, case):
    from scipy import ndimage

    opened, closed = _sizes(case)
    out = case.args[0] > 0
    if opened:
        out = ndimage.binary_opening(out, np.ones((opened, opened), bool))
    if closed:
        out = ndimage.binary_closing(out, np.ones((closed, closed), bool))
    if _values_equal(255 * out, expected):  # no border effect in this case
        return None
    if _values_equal(actual, 255 * out) or _values_equal(actual, out):
        return ("right inside the image, wrong at its border: scipy.ndimage's erosion treats the outside as "
                "background, so blobs that touch the border shrink. OpenCV's leaves them alone: use "
                "cv2.erode and cv2.dilate.")
    return None


def _hint_cm_zero_one(actual, expected, case):
    if _values_equal(actual, expected > 0):
        return "your mask is 0/1 (or False/True); keep the mask's 0/255 and its dtype uint8."
    return None


def _new_array(student):
    """``student`` made to fail when it returns its input mask itself (or a view of it)."""

    @functools.wraps(student)
    def call(mask, *args, **kwargs):
        __tracebackhide__ = True  # noqa: F841
        before = np.array(mask, copy=True)
        cleaned = student(mask, *args, **kwargs)
        # A mask changed in place is reported as such by run_check.
        if isinstance(cleaned, np.ndarray) and np.shares_memory(cleaned, mask) and np.array_equal(mask, before):
            raise ValueError(
                "your clean_mask returned the input mask itself (or a view of it), not a new array: whoever "
                "then changes the cleaned mask changes the caller's mask too. When no step runs, return a "
                "copy.")
        return cleaned

    return call


def clean_mask(student):
    """Check ``clean_mask(mask, open_size=0, close_size=0)``: an opening, then a closing, built from
    OpenCV's erosion and dilation (ready-made openings and closings are refused)."""
    rng = np.random.default_rng(4)
    specks = _square(np.zeros((30, 40), np.uint8), 10, 8, 14, 12)
    specks[rng.random((30, 40)) > 0.97] = 255
    holed = _square(_square(np.zeros((32, 32), np.uint8), 6, 6, 20, 20), 14, 13, 3, 4, 0)
    gap = _square(_square(np.zeros((24, 40), np.uint8), 4, 6, 14, 12), 21, 6, 14, 12)
    border = _square(_square(np.zeros((26, 30), np.uint8), 0, 0, 9, 26), 21, 10, 9, 9)
    noisy = np.where(rng.random((48, 64)) > 0.9, 255, 0).astype(np.uint8)
    _square(noisy, 20, 14, 24, 20)
    noisy[22:27, 28:33] = 0
    cases = [
        Case("specks around a blob, open_size=3", (specks,), {"open_size": 3}),
        Case("a blob with a hole, close_size=5", (holed,), {"close_size": 5}),
        Case("two fragments 3 px apart, close_size=5", (gap,), {"close_size": 5}),
        Case("blobs touching the border, open_size=3", (border,), {"open_size": 3}),
        Case("both steps on a noisy 48x64 mask, open 3 then close 7", (noisy,), {"open_size": 3, "close_size": 7}),
        Case("open_size=0, close_size=5 (skip the opening)", (specks,), {"open_size": 0, "close_size": 5}),
        Case("both sizes 0: the mask unchanged", (noisy,)),
    ]
    watched = _new_array(student) if callable(student) else student
    try:
        return run_check("clean_mask", watched, _reference("clean_mask"), cases, compare=compare_arrays(),
                         hints=[_hint_cm_zero_one, _hint_tm_dtype, _hint_cm_zero_size, _hint_cm_swapped,
                                _hint_cm_order, _hint_cm_kernel, _hint_cm_half, _hint_cm_scipy_border],
                         forbidden=[_REFERENCE, *_ready_made_morphology()])
    except CheckFailure as failure:
        used = next((name for name in _ready_made_morphology() if f"calls {name}," in str(failure)), None)
        if used is None:
            raise
        hint = ("the exercise builds the opening and the closing from cv2.erode and cv2.dilate, so that the "
                "order of each pair is yours to work out; a ready-made opening or closing does it for you.")
        refused = CheckFailure(f"clean_mask: your function calls {used}.\n  Hint: {hint}")
        refused.mistake, refused.hint = "clean_mask/ready-made", hint
        raise refused from None


def _ready_made_morphology():
    """The ready-made openings and closings that clean_mask must not call (scikit-image's only when
    it is loaded: importing it for the check alone would cost a second)."""
    import sys

    names = ["cv2.morphologyEx"] + [f"scipy.ndimage.{kind}_{step}" for kind in ("binary", "grey")
                                    for step in ("opening", "closing")]
    if "skimage" in sys.modules:
        names += [f"skimage.morphology.{name}" for name in ("opening", "closing", "binary_opening", "binary_closing")]
    return names


# --------------------------------------------------------------------------- the stand-ins

def _stand_ins(*names):
    """The course's references for the earlier exercises a later one calls by name."""
    return {name: _reference(name) for name in names}


# --------------------------------------------------------------------------- three_frame_mask

def _two_masks(case):
    ref_fd, ref_tm = _reference("frame_difference"), _reference("threshold_mask")
    g0, g1, g2 = case.args[:3]
    t = case.kwargs.get("thresh", case.args[3] if len(case.args) > 3 else 30)
    diffs = ref_fd(g0, g1), ref_fd(g1, g2), ref_fd(g0, g2)
    return [ref_tm(d, t) for d in diffs], diffs, t


def _hint_3f_union(actual, expected, case):
    (m01, m12, _), _, _ = _two_masks(case)
    if _values_equal(actual, np.maximum(m01, m12)):
        return ("your mask is the union (OR) of the two masks: it keeps both ghosts, where the object was "
                "at frame 0 and where it will be at frame 2. Which pixels are marked in both differences?")
    return None


def _hint_3f_outer(actual, expected, case):
    (m01, m12, m02), _, _ = _two_masks(case)
    if any(_values_equal(actual, c) for c in (np.minimum(m01, m02), np.minimum(m02, m12), m02)):
        return ("you compared gray0 with gray2: that difference does not involve the middle frame, whose "
                "mask this is.")
    return None


def _hint_3f_one(actual, expected, case):
    (m01, m12, _), _, _ = _two_masks(case)
    if _values_equal(actual, m01) or _values_equal(actual, m12):
        return ("your mask is one two-frame mask only, ghost included: the frames on both sides of the "
                "middle one are needed to tell the object from its ghosts.")
    return None


def _hint_3f_mean(actual, expected, case):
    _, (d01, d12, _), t = _two_masks(case)
    mean = (d01.astype(np.float64) + d12) / 2
    if _values_equal(actual, 255 * (mean > t)) or _values_equal(actual, 255 * (d01.astype(np.int64) + d12 > t)):
        return ("you thresholded the sum or the mean of the two differences: a large change in one of them "
                "(a ghost) is then enough, while a ghost is large in one difference only.")
    return None


def _hint_3f_zero_one(actual, expected, case):
    (m01, m12, _), _, _ = _two_masks(case)
    both = (m01 > 0) & (m12 > 0)
    if isinstance(actual, np.ndarray) and np.any(both) and _values_equal(actual, both):
        dtype = "" if actual.dtype == np.uint8 else f"your mask is {actual.dtype} (a mask is uint8, as OpenCV needs), and "
        return (f"{dtype}your mask holds 0 and 1 (or False and True); a mask holds 255 for motion. On uint8, "
                "255 times 255 wraps around to 1, and np.logical_and gives booleans: combine the masks so "
                "that 255 stays 255.")
    return None


def three_frame_mask(student):
    """Check ``three_frame_mask(gray0, gray1, gray2, thresh=30)`` (the middle frame's AND mask)."""
    rng = np.random.default_rng(5)
    texture = rng.integers(40, 90, (40, 56), dtype=np.uint8)
    square = []
    for x in (4, 20, 36):  # a bright 10x12 square, 16 px per frame: no overlap
        frame = texture.copy()
        frame[14:24, x:x + 12] = 230
        square.append(frame)
    appears = [texture.copy(), texture.copy(), square[2]]
    small = [rng.integers(0, 256, (4, 5), dtype=np.uint8) for _ in range(3)]
    at = [np.array([[0, 0, 0]], np.uint8), np.array([[30, 31, 31]], np.uint8), np.array([[0, 0, 61]], np.uint8)]
    extremes = [np.array([[0, 255]], np.uint8), np.array([[255, 0]], np.uint8), np.array([[0, 255]], np.uint8)]
    cases = [
        Case("a random 4x5 triple, thresh=50", tuple(small), {"thresh": 50}),
        Case("a square moving 16 px per frame (default thresh)", tuple(square)),
        Case("the square at the middle frame, thresh=20 by position", (*square, 20)),
        Case("an object that appears only in gray2 (nothing moved at gray1)", tuple(appears)),
        Case("differences of exactly 30 and 31, thresh=30", tuple(at), {"thresh": 30}),
        Case("uint8 extremes 0 and 255", tuple(extremes)),
        Case("a non-square 7x3 triple, thresh=10", tuple(rng.integers(0, 40, (7, 3), dtype=np.uint8)
                                                          for _ in range(3)), {"thresh": 10}),
    ]
    return run_check("three_frame_mask", student, _reference("three_frame_mask"), cases, compare=compare_arrays(),
                     hints=[_hint_3f_zero_one, _hint_3f_union, _hint_3f_outer, _hint_3f_one,
                            _hint_3f_mean, _hint_tm_dtype],
                     forbidden=[f"{_REFERENCE}.three_frame_mask", f"{_REFERENCE}.ThreeFrameDifference",
                                f"{_REFERENCE}.detect_motion"],
                     stand_ins=_stand_ins("frame_difference", "threshold_mask"))


# --------------------------------------------------------------------------- running_average_step

def _ra_parameters(case):
    names = ("background", "gray", "alpha", "thresh", "selective")
    values = dict(zip(names, case.args))
    values.update(case.kwargs)
    return (values["background"].astype(np.float64), values["gray"].astype(np.float64),
            values.get("alpha", 0.05), values.get("thresh", 10), values.get("selective", False))


def _ra_variant(case, *, weights="right", where="right", compare_with="old"):
    """(mask, background) of a typical wrong running-average step."""
    old, frame, alpha, thresh, selective = _ra_parameters(case)
    moved = (1 - alpha) * old + alpha * frame if weights == "right" else alpha * old + (1 - alpha) * frame
    reference_for_mask = old if compare_with == "old" else (1 - alpha) * old + alpha * frame
    mask = np.where(np.abs(frame - reference_for_mask) > thresh, 255, 0).astype(np.uint8)
    if where == "right":
        update = (mask == 0) if selective else np.ones(mask.shape, bool)
    elif where == "everywhere":
        update = np.ones(mask.shape, bool)
    elif where == "moving":
        update = mask > 0
    else:  # "always selective"
        update = mask == 0
    return mask, np.where(update, moved, old)


def _ra_pair(actual):
    if isinstance(actual, (tuple, list)) and len(actual) == 2 and all(isinstance(a, np.ndarray) for a in actual):
        return actual
    return None


def _ra_matches(actual, variant) -> bool:
    pair = _ra_pair(actual)
    return pair is not None and _values_equal(pair[0], variant[0]) and pair[1].shape == variant[1].shape and bool(
        np.allclose(pair[1].astype(np.float64), variant[1], atol=1e-6))


def _hint_ra_order(actual, expected, case):
    pair = _ra_pair(actual)
    if pair is not None and pair[0].dtype.kind == "f" and pair[1].dtype == np.uint8:
        return "the two results come back in the wrong order: return (mask, background), the mask first."
    return None


def _hint_ra_weights(actual, expected, case):
    if _ra_matches(actual, _ra_variant(case, weights="swapped")):
        return ("the weights are swapped: with alpha small, your background follows the newest frame almost "
                "entirely and forgets the past at once. Check your recursion against the model's weights.")
    return None


def _hint_ra_selective(actual, expected, case):
    _, _, _, _, selective = _ra_parameters(case)
    if selective and _ra_matches(actual, _ra_variant(case, where="everywhere")):
        return ("with selective set, only the still pixels (mask 0) are updated; you updated every pixel, "
                "so the moving objects smear into the background.")
    if not selective and _ra_matches(actual, _ra_variant(case, where="always selective")):
        return ("with selective off, every pixel is updated; you kept the moving pixels' old background "
                "whatever the selective argument.")
    if _ra_matches(actual, _ra_variant(case, where="moving")):
        return ("you updated the moving pixels (mask 255) and kept the still ones: the selective update is "
                "the other way round, the background learns only where nothing moves.")
    return None


def _hint_ra_updated_first(actual, expected, case):
    if _ra_matches(actual, _ra_variant(case, compare_with="new")):
        return ("your mask compares the frame with the background after its update: compare I_k with "
                "B_{k-1} first (that is the mask), then update the background.")
    return None


def _hint_ra_integer(actual, expected, case):
    pair = _ra_pair(actual)
    if pair is not None and pair[1].dtype.kind in "ui":
        return (f"your background is {pair[1].dtype}: a running average is a float image. In integers the "
                f"small steps of a running average, fractions of a gray level, are rounded away, and on uint8 I - B wraps around; compute in "
                f"float64.")
    return None


def _hint_ra_rounded(actual, expected, case):
    pair = _ra_pair(actual)
    if pair is None or pair[1].shape != expected[1].shape or pair[1].dtype.kind != "f":
        return None
    got, want = pair[1], expected[1]
    if np.array_equal(got, np.round(got)) and not np.array_equal(want, np.round(want)) and np.all(np.abs(got - want) <= 1):
        return ("your background holds whole numbers only: it was rounded (np.round, or a trip through uint8 or "
                "int). A running average moves by a fraction of a gray level per frame, which "
                "rounding loses; keep the background in float64 throughout.")
    return None


def _compare_ra(actual, expected, case):
    pair = _ra_pair(actual)
    if pair is None:
        return f"expected a pair (mask, background) of arrays, got {describe(actual)}"
    problem = compare_arrays()(pair[0], expected[0], case)
    if problem:
        return f"mask: {problem}"
    problem = compare_arrays(atol=1e-6)(pair[1], expected[1], case)
    return f"background: {problem}" if problem else None


def running_average_step(student):
    """Check ``running_average_step(background, gray, alpha=0.05, thresh=10, selective=False)``."""
    rng = np.random.default_rng(6)
    flat = np.full((12, 16), 80.0)
    with_square = np.full((12, 16), 86, np.uint8)  # still pixels 6 above the background: they learn
    with_square[3:8, 4:10] = 200
    noisy = rng.uniform(60, 120, (20, 30))
    frame = np.clip(noisy + rng.normal(0, 6, noisy.shape), 0, 255).astype(np.uint8)
    frame[5:12, 8:20] = 230
    exact = np.array([[100.0, 100.0, 100.0]])
    cases = [
        Case("a random 3x4 pair, alpha=0.5, thresh=10", (rng.uniform(0, 255, (3, 4)),
                                                         rng.integers(0, 256, (3, 4), dtype=np.uint8)),
             {"alpha": 0.5, "thresh": 10}),
        Case("a square over a flat background, alpha=0.25, thresh=30", (flat, with_square),
             {"alpha": 0.25, "thresh": 30}),
        Case("the same, selective=True", (flat, with_square), {"alpha": 0.25, "thresh": 30, "selective": True}),
        Case("a noisy 20x30 frame with an object, the defaults", (noisy, frame)),
        Case("the same, selective=True by position (alpha 0.05, thresh 10)", (noisy, frame, 0.05, 10, True)),
        Case("alpha=1: the background becomes the frame", (noisy, frame), {"alpha": 1.0, "thresh": 10}),
        Case("differences of 9, 10 and 11 with thresh=10, selective=True",
             (exact, np.array([[109, 110, 111]], np.uint8)), {"alpha": 0.5, "thresh": 10, "selective": True}),
    ]
    return run_check("running_average_step", student, _reference("running_average_step"), cases,
                     compare=_compare_ra,
                     hints=[_hint_ra_order, _hint_ra_integer, _hint_ra_rounded, _hint_ra_weights, _hint_ra_selective,
                            _hint_ra_updated_first],
                     forbidden=["cv2.accumulateWeighted", f"{_REFERENCE}.running_average_step",
                                f"{_REFERENCE}.RunningAverage"],
                     stand_ins=_stand_ins("threshold_mask"))


# --------------------------------------------------------------------------- annotate_motion

class _Stream:
    """Frames as a video gives them: read once, in order, with no len() and no indexing.

    Iterating returns the stream itself (like a generator or a file). Each frame comes
    read-only, so that drawing into it fails at once instead of changing the caller's video;
    with ``writable=True`` (the debug probes) each frame is a writable copy, kept, so that a
    drawing is found afterwards instead of stopping the loop. ``exhausted`` records a read
    past the end (a loop that does not stop when the video does).
    """

    reading = None  # the stream last read from: the paced difference looks at it

    def __init__(self, frames, *, writable=False):
        self._frames = [np.array(f) for f in frames]
        self._next = 0
        self._differences = 0
        self._writable = writable
        self.handed_out = []
        self.exhausted = False

    def __iter__(self):
        return self

    def __next__(self):
        if self._next >= len(self._frames):
            self.exhausted = True
            raise StopIteration
        if self._writable:
            frame = self._frames[self._next].copy()
            self.handed_out.append(frame)
        else:
            frame = self._frames[self._next].view()
            frame.flags.writeable = False
        self._next += 1
        _Stream.reading = self
        return frame

    def drawn_into(self) -> bool:
        """Whether a frame handed out was changed by the caller."""
        return any(not np.array_equal(out, original) for out, original in zip(self.handed_out, self._frames))

    def __repr__(self):
        return f"a stream of {len(self._frames)} frames"


def _paced(difference):
    """``difference`` (the reference frame_difference, or cv2.absdiff), failing when the stream was
    read ahead of the loop.

    The n-th difference of a streaming loop comes after reading n + 1 frames; more means the
    whole stream was held in memory first, which a long video does not allow.
    """

    def paced(frame1, frame2, *args):
        stream = _Stream.reading
        if stream is not None:
            stream._differences += 1
            if stream._next > stream._differences + 1:
                raise MemoryError(
                    f"your loop read {stream._next} frames before its difference number {stream._differences}: "
                    f"it holds the stream in memory (a list of all its frames?), and a long video does not fit "
                    f"there. Process each frame as it is read, keeping only the previous gray frame.")
        return difference(frame1, frame2, *args)

    return paced


def _paced_frame_difference(frame1, frame2):
    return _paced(_reference("frame_difference"))(frame1, frame2)


def _stream_frames(case):
    return case.args[0]._frames


def _am_parameters(case):
    names = ("frames", "thresh", "min_area", "blur", "close_size")
    values = dict(zip(names, case.args))
    values.update(case.kwargs)
    return {key: values[key] for key in names[1:] if key in values}


def _am_boxes(frames, *, pairs="consecutive", blur_used=True, blur_first=True, **options):
    """Boxes per frame of a typical wrong loop, with the references doing each step."""
    import cv2

    ref = {name: _reference(name) for name in ("frame_difference", "threshold_mask", "clean_mask", "motion_boxes")}
    thresh, min_area = options.get("thresh", 30), options.get("min_area", 100)
    blur, close_size = options.get("blur", 0), options.get("close_size", 0)
    grays = [cv2.cvtColor(f, cv2.COLOR_BGR2GRAY) for f in frames]
    if blur and blur_used:
        grays = [cv2.GaussianBlur(g, (blur, blur), 0) if k or blur_first else g for k, g in enumerate(grays)]
    if pairs == "consecutive":
        index_pairs = [(k - 1, k) for k in range(1, len(grays))]
    elif pairs == "first":
        index_pairs = [(0, k) for k in range(1, len(grays))]
    else:  # "disjoint": (0, 1), (2, 3), ...
        index_pairs = [(k - 1, k) for k in range(1, len(grays), 2)]
    out = []
    for a, b in index_pairs:
        mask = ref["clean_mask"](ref["threshold_mask"](ref["frame_difference"](grays[a], grays[b]), thresh),
                                 close_size=close_size)
        out.append(sorted(ref["motion_boxes"](mask, min_area)))
    return out


def _am_results(actual):
    return actual if isinstance(actual, (list, tuple)) else None


def _am_box_lists(actual):
    """The boxes of each result, normalised, or None if the results are not (boxes, picture) pairs."""
    results = _am_results(actual)
    if results is None:
        return None
    boxes = []
    for item in results:
        if not isinstance(item, (tuple, list)) or len(item) != 2:
            return None
        got = _normalise_boxes(item[0])
        if isinstance(got, str):
            return None
        boxes.append(got)
    return boxes


def _compare_am(actual, expected, case):
    results = _am_results(actual)
    if results is None:
        return f"expected a list of (boxes, picture) pairs, got {describe(actual)}"
    frames = _stream_frames(case)
    if len(results) != len(expected):
        return (f"the stream has {len(frames)} frames, so {len(expected)} result(s) are expected (one per frame "
                f"after the first), got {len(results)}")
    for k, (item, (want_boxes, _)) in enumerate(zip(results, expected), start=1):
        if not isinstance(item, (tuple, list)) or len(item) != 2:
            return f"result {k - 1} is {describe(item)}; each result is a pair (boxes, picture)"
        boxes, picture = item
        problem = _compare_boxes(boxes, want_boxes, case)
        if problem:
            return f"frame {k} (result {k - 1}): {problem}"
        frame = frames[k]
        if not isinstance(picture, np.ndarray) or picture.shape != frame.shape or picture.dtype != np.uint8:
            return (f"frame {k}: the picture must be the frame with its boxes drawn, an array of shape "
                    f"{frame.shape} and dtype uint8; got {describe(picture)}")
        changed = np.any(picture != frame, axis=2)
        near = np.zeros(changed.shape, bool)
        for x, y, w, h in want_boxes:
            near[max(y - 4, 0):y + h + 4, max(x - 4, 0):x + w + 4] = True
        if np.any(changed & ~near):
            y, x = (int(v) for v in np.argwhere(changed & ~near)[0])
            return (f"frame {k}: the picture differs from the frame at (x={x}, y={y}), far from every box; draw "
                    f"only the boxes, on a copy of the frame")
        if want_boxes and not np.any(changed):
            return f"frame {k}: the picture shows none of the {len(want_boxes)} box(es); draw them on it"
        if _outline_too_large(want_boxes, picture):
            return f"frame {k}: {LISTING_DEFECTS['corner'][3:]}"
        if not np.array_equal(picture, expected[k - 1][1]):
            return f"frame {k}: {_am_drawing_problem(picture, frame, expected[k - 1][1])}"
    return None


def _am_drawing_problem(picture, frame, want) -> str:
    """How ``picture`` differs from ``want``, the frame with its boxes drawn as the docstring asks."""
    drawn, want_drawn = (int(np.any(image != frame, axis=2).sum()) for image in (picture, want))
    if drawn < want_drawn:
        return (f"the outlines are thinner than asked ({drawn} pixels drawn, where outlines 2 px thick take "
                f"{want_drawn}); the docstring asks for 2 px")
    y, x = (int(v) for v in np.argwhere(np.any(picture != want, axis=2))[0])
    return (f"the picture differs at (x={x}, y={y}), BGR {tuple(int(c) for c in picture[y, x])}, from the frame "
            f"with its boxes drawn as the docstring asks: pure green (0, 255, 0), 2 px thick, each outline from "
            f"the box's first pixel to its last")


def _hint_am_first(actual, expected, case):
    boxes = _am_box_lists(actual)
    frames, options = _stream_frames(case), _am_parameters(case)
    if boxes is None or len(frames) < 3:
        return None
    if boxes == _am_boxes(frames, pairs="first", **options):
        return ("every frame was compared with the first one: after each turn the current frame becomes "
                "the previous one, as the notes' loop passes frame2 on to frame1.")
    if boxes == _am_boxes(frames, pairs="disjoint", **options):
        return ("you read the frames two at a time, (0, 1), (2, 3), ...: each frame is compared with the one "
                "just before it, so every frame but the first is both the new frame and, next turn, the "
                "previous one.")
    return None


def _hint_am_count(actual, expected, case):
    results = _am_results(actual)
    if results is None:
        return None
    frames = _stream_frames(case)
    if len(results) == len(frames) and frames:
        return ("you returned a result for the first frame too: it has no previous frame, so the results "
                "start at the second frame.")
    if len(results) == len(expected) - 1 and len(expected) > 0:
        return ("one result is missing: the last frame counts too. Loop until the stream ends (a for loop "
                "over the frames), not one frame less.")
    return None


def _hint_am_blur(actual, expected, case):
    boxes = _am_box_lists(actual)
    options = _am_parameters(case)
    if boxes is None or not options.get("blur"):
        return None
    if boxes == _am_boxes(_stream_frames(case), blur_used=False, **options):
        return "the blur argument was not applied: blur each gray frame (Gaussian, blur x blur) before differencing."
    if boxes == _am_boxes(_stream_frames(case), blur_first=False, **options):
        return ("the first frame was not blurred: it becomes the previous frame of the first difference, so it "
                "needs the same gray and blur as every other frame. Blur right after the gray conversion, "
                "before you test whether there is a previous frame.")
    return None


def _stream_errors(student):
    """``student`` with the stream's typical errors explained (the rest pass through)."""

    @functools.wraps(student)
    def call(*args, **kwargs):
        __tracebackhide__ = True  # noqa: F841
        try:
            return student(*args, **kwargs)
        except StopIteration:
            raise StopIteration(
                "next() found no frame left. A stream can end at any time, even before its first frame (an "
                "empty or unreadable video): loop over the frames with a for loop, or give next a default and "
                "test for it.") from None
        except TypeError as error:
            if "subscriptable" in str(error) or "len()" in str(error):
                raise TypeError(
                    f"{error}. frames is a stream, as a video is: it can be read once, in order, with a for "
                    f"loop; it has no len() and no indexing. Keep only the previous frame, in a variable.") from None
            raise
        except Exception as error:  # noqa: BLE001 - cv2.error is not a ValueError
            if "read-only" in str(error) or "readonly" in str(error):
                raise ValueError(
                    "you drew into a frame of the stream (the frames come read-only here to show it). In "
                    "the notes' loop, frame2 becomes frame1, so boxes drawn into it come back as motion in the "
                    "next difference, and the caller's video changes. Draw on a copy of the frame.") from None
            raise

    return call


class _OpenCV(types.ModuleType):
    """OpenCV as the debug probes show it to the student's loop: the real module, except that the
    window calls are recorded (a kernel has none), ``absdiff`` is paced like the reference
    difference, and ``findContours`` can answer as OpenCV 3 does, with three values."""

    def __init__(self, *, opencv3=False, escape=False):
        super().__init__("cv2")
        import cv2

        self._cv2, self._opencv3, self._escape, self.windows = cv2, opencv3, escape, []

    def __getattr__(self, name):
        return getattr(self._cv2, name)

    def imshow(self, *args, **kwargs):
        self.windows.append("cv2.imshow")

    def waitKey(self, *args, **kwargs):  # noqa: N802 - OpenCV's name
        self.windows.append("cv2.waitKey")
        stream = _Stream.reading
        # With escape, the user presses Esc once the last frame is read: the notes' own way out of
        # their loop, so that the probe sees the defects behind the end of the video.
        return 27 if self._escape and stream is not None and stream._next >= len(stream._frames) else -1

    def destroyAllWindows(self, *args, **kwargs):  # noqa: N802 - OpenCV's name
        self.windows.append("cv2.destroyAllWindows")

    def absdiff(self, *args):
        return _paced(self._cv2.absdiff)(*args)

    def findContours(self, image, *args, **kwargs):  # noqa: N802 - OpenCV's name
        contours, hierarchy = self._cv2.findContours(image, *args, **kwargs)
        return (image, contours, hierarchy) if self._opencv3 else (contours, hierarchy)


def _probe(student, frames, *, opencv3=False, escape=False, **options):
    """Run the student's loop once on a writable stream: ``(results or None, error or None, stream, opencv)``.

    The run goes through run_check (time limit, forbidden calls, unfinished code), with the
    earlier exercises' references standing in and the probing OpenCV in place of cv2.
    """
    stream, opencv = _Stream(frames, writable=True), _OpenCV(opencv3=opencv3, escape=escape)
    stand_ins = {**_stand_ins("threshold_mask", "clean_mask", "motion_boxes"),
                 "frame_difference": _paced_frame_difference}
    loop = with_stand_ins(student, stand_ins)
    if isinstance(loop, types.FunctionType):
        loop.__globals__["cv2"] = opencv
    outcome = {"results": None, "error": None}

    @functools.wraps(student)
    def run():
        try:
            outcome["results"] = loop(stream, **options)
        except NotImplementedError:
            raise  # run_check says what is unfinished
        except Exception as error:  # noqa: BLE001 - the probe reads the error
            outcome["error"] = error
        return 0

    with contextlib.redirect_stdout(io.StringIO()):
        run_check("annotate_motion", run, lambda: 0, [Case("a probe of the loop")], compare=lambda *args: None,
                  forbidden=[f"{_REFERENCE}.annotate_motion", f"{_REFERENCE}.detect_motion",
                             f"{_REFERENCE}.FrameDifference"])
    return outcome["results"], outcome["error"], stream, opencv


def _probe_frames():
    """Five BGR frames of two bright squares, 3 px apart, crossing a texture at 10 px per frame: each
    of the probe's arguments changes the boxes (a closing joins the two squares' blobs)."""
    import cv2

    rng = np.random.default_rng(9)
    texture = rng.integers(40, 90, (40, 56), dtype=np.uint8)
    frames = []
    for k in range(5):
        frame = texture.copy()
        frame[10:18, 3 + 10 * k:13 + 10 * k] = 220
        frame[21:29, 3 + 10 * k:13 + 10 * k] = 220
        frames.append(cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR))
    return frames


# The probe's settings, and for each argument another value that changes the boxes of the probe frames.
_PROBE_SETTINGS = {"thresh": 30, "min_area": 20, "blur": 0, "close_size": 0}
_PROBE_CHANGES = {"thresh": 200, "min_area": 300, "blur": 5, "close_size": 5}


def _is_unpacking(error) -> bool:
    return isinstance(error, ValueError) and "unpack" in str(error)


# The notes' listing's defects, as the probes find them: (what is wrong, why it matters).
LISTING_DEFECTS = {
    "window": "it calls {calls}: a Jupyter kernel (or a server) has no window to show them in. Return the "
              "pictures; the caller shows them.",
    "end": "it does not stop when the frames run out, or it uses what it read past them: after the last frame "
           "the video's read gives nothing (OpenCV's read returns False and None), and whatever uses that None "
           "fails. The loop must end with the stream, and use only the frames it read.",
    "once": "it finds boxes only once, after the loop ({count} result(s) for {frames} frames): there the mask is "
            "the last frame's only, and the boxed frame that the notes promise is never shown. The contour "
            "step belongs inside the loop, once per frame.",
    "short": "a video with fewer than two frames makes it fail ({error}); it must then return no result.",
    "drawn": "it draws the boxes into the stream's own frame: that frame becomes the previous one, so the "
             "boxes come back as motion in the next difference (and the caller's video changes). Draw on a copy.",
    "opencv3": "it unpacks two values from findContours, which OpenCV 3 returns as three (image, contours, "
               "hierarchy): on OpenCV 3 the loop fails. Take the contours in a way that works in every version.",
    "corner": "it draws each outline one pixel too large: OpenCV's second corner is inclusive, so a corner at "
              "x + w, y + h lies outside the box, which covers the columns x .. x + w - 1 and the rows y .. y + h - 1. "
              "The outline's second corner is the box's last pixel.",
    "arguments": "it ignores its argument(s) {names}: the threshold, min_area, blur and close_size are the "
                 "caller's (\"adjust the area threshold as needed\"), not the notes' constants.",
}


def _outline_too_large(boxes, picture) -> bool:
    """Whether some box's outline reaches one pixel past the course's: drawn to (x + w, y + h)
    instead of the box's last pixel (x + w - 1, y + h - 1). OpenCV's second corner is inclusive."""
    if not isinstance(picture, np.ndarray) or picture.ndim != 3 or picture.shape[2] != 3:
        return False
    green = np.all(picture == (0, 255, 0), axis=2)
    for x, y, w, h in boxes:
        column, row = x + w + 1, y + h + 1  # the course's 2 px outline reaches x + w and y + h
        if (w > 2 and h > 2 and column < green.shape[1] and row < green.shape[0]
                and green[y + 1:y + h - 1, column].all() and green[row, x + 1:x + w - 1].all()):
            return True
    return False


def _listing_defects(student) -> list[tuple[str, str]]:
    """The notes' defects still in the student's loop, each said once: (its LISTING_DEFECTS key, the text).

    Two probes: one as a video ends (the end of the stream), and one where the user presses Esc
    at the last frame, the listing's own way out, which reaches the steps behind the loop. An
    argument that the code never reads is ignored however the probes end. An error that is not
    one of the defects (indexing the stream, a list of all its frames) is left to the comparison
    with the reference that follows, which explains it.
    """
    frames = _probe_frames()
    found = []
    _, error, stream, opencv = _probe(student, frames, **_PROBE_SETTINGS)
    if opencv.windows:
        found.append(("window", LISTING_DEFECTS["window"].format(calls=" and ".join(sorted(set(opencv.windows))))))
    if (error is not None and stream.exhausted and not isinstance(error, MemoryError)
            and not _is_unpacking(error)):
        found.append(("end", LISTING_DEFECTS["end"]))
    results, error, stream, _ = _probe(student, frames, escape=True, **_PROBE_SETTINGS)
    if stream.drawn_into():
        found.append(("drawn", LISTING_DEFECTS["drawn"]))
    if error is None and not any(key == "end" for key, _ in found):  # the same defect, met before any frame
        for few in ([], frames[:1]):
            _, short_error, _, _ = _probe(student, few)
            if short_error is not None:
                found.append(("short", LISTING_DEFECTS["short"].format(error=type(short_error).__name__)))
                break
    _, error3, _, _ = _probe(student, frames, opencv3=True, escape=True, **_PROBE_SETTINGS)
    if _is_unpacking(error3):
        found.append(("opencv3", LISTING_DEFECTS["opencv3"]))
    boxes = _am_box_lists(results) if error is None else None
    if boxes is not None and len(boxes) <= 1:  # five frames: four results
        found.append(("once", LISTING_DEFECTS["once"].format(count=len(boxes), frames=len(frames))))
    if boxes is not None and any(_outline_too_large(b, item[1]) for b, item in zip(boxes, results)):
        found.append(("corner", LISTING_DEFECTS["corner"]))
    ignored = []
    if boxes:
        for name, value in _PROBE_CHANGES.items():
            changed = {**_PROBE_SETTINGS, name: value}
            other, other_error, _, _ = _probe(student, frames, escape=True, **changed)
            # Ignored: the loop's boxes stay the same where the course's change (a loop that boxes
            # once, after the loop, is compared on the last frame). Judged by behaviour, not by
            # reading the code: the grader's judge sees only what the function does.
            ours, theirs = _am_boxes(frames, **_PROBE_SETTINGS), _am_boxes(frames, **changed)
            if len(boxes) == 1:
                ours, theirs = ours[-1:], theirs[-1:]
            if other_error is None and _am_box_lists(other) == boxes and theirs != ours:
                ignored.append(name)
    if ignored:
        ignored = [name for name in _PROBE_SETTINGS if name in ignored]
        found.append(("arguments", LISTING_DEFECTS["arguments"].format(names=" and ".join(ignored))))
    return found


def annotate_motion(student):
    """Check ``annotate_motion(frames, thresh=30, min_area=100, blur=0, close_size=0)``, the notes' loop fixed.

    First the notes' defects (LISTING_DEFECTS) are probed for, and every one still in the loop is
    named and counted; then the loop is compared with the reference on six streams.
    """
    __tracebackhide__ = True  # noqa: F841
    import cv2

    if callable(student):
        defects = _listing_defects(student)
        if defects:
            failure = CheckFailure(f"annotate_motion: {len(defects)} of the notes' defects are still in it:\n  - "
                                   + "\n  - ".join(text for _, text in defects))
            failure.mistake, failure.hint = f"annotate_motion/listing-{defects[0][0]}", defects[0][1]
            raise failure from None
    rng = np.random.default_rng(8)
    texture = rng.integers(40, 90, (40, 56), dtype=np.uint8)
    moving = []
    for k in range(5):
        frame = texture.copy()
        frame[12:24, 3 + 10 * k:3 + 10 * k + 10] = 220
        moving.append(cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR))
    noisy = [np.clip(f.astype(np.int16) + rng.normal(0, 4, f.shape).astype(np.int16), 0, 255).astype(np.uint8)
             for f in moving]
    still = [moving[0].copy() for _ in range(3)]

    def case(label, frames, *args, **kwargs):
        return Case(label, (_Stream(frames), *args), kwargs)

    cases = [
        case("a square moving 10 px per frame, 5 frames, min_area=20", moving, min_area=20),
        case("two frames only", moving[:2], thresh=30, min_area=20),
        case("a still video: no motion", still),
        case("noisy frames, blur=5, close_size=7, thresh=15 by position", noisy, 15, 20, 5, 7),
        case("a single frame: nothing to compare", moving[:1]),
        case("an empty stream (a video with no frames)", []),
    ]
    watched = student
    if callable(student):
        stand_ins = {**_stand_ins("threshold_mask", "clean_mask", "motion_boxes"),
                     "frame_difference": _paced_frame_difference}
        loop = with_stand_ins(student, stand_ins)
        if isinstance(loop, types.FunctionType):
            loop.__globals__["cv2"] = _OpenCV()
        watched = _stream_errors(loop)
    return run_check("annotate_motion", watched, _reference("annotate_motion"), cases, compare=_compare_am,
                     hints=[_hint_am_count, _hint_am_first, _hint_am_blur],
                     forbidden=[f"{_REFERENCE}.annotate_motion", f"{_REFERENCE}.detect_motion",
                                f"{_REFERENCE}.FrameDifference"])


# --------------------------------------------------------------------------- detection_counts

def _dc_iou(a, b, *, inclusive=False, clip=True, subtract=True):
    """The IoU of two boxes, computed right or with a typical mistake."""
    extra = -1 if inclusive else 0
    w = min(a[0] + a[2] + extra, b[0] + b[2] + extra) - max(a[0], b[0])
    h = min(a[1] + a[3] + extra, b[1] + b[3] + extra) - max(a[1], b[1])
    inter = max(w, 0) * max(h, 0) if clip else w * h
    union = a[2] * a[3] + b[2] * b[3] - (inter if subtract else 0)
    return inter / union if union > 0 else 0.0


def _dc_in_turn(detected, truth, keep, *, best):
    """(tp, fp, fn) of a matcher that lets each detection, in list order, take one free true box:
    the first one over the threshold, or (``best``) the one it overlaps most."""
    used = set()
    for d in detected:
        free = [(_dc_iou(d, t), -j, j) for j, t in enumerate(truth) if j not in used and keep(_dc_iou(d, t))]
        if free:
            used.add((max(free) if best else min(free, key=lambda item: item[2]))[2])
    return len(used), len(detected) - len(used), len(truth) - len(used)


def _dc_optimal(detected, truth, threshold):
    """(tp, fp, fn) of an optimal assignment (the Hungarian method) of the most total IoU, its pairs
    below the threshold dropped: a sound matcher, but not the greedy rule asked for."""
    from scipy.optimize import linear_sum_assignment

    if not detected or not truth:
        return 0, len(detected), len(truth)
    overlap = np.array([[_dc_iou(d, t) for t in truth] for d in detected])
    rows, columns = linear_sum_assignment(overlap, maximize=True)
    tp = int(np.sum(overlap[rows, columns] >= threshold))
    return tp, len(detected) - tp, len(truth) - tp


def _dc_variant(case, *, rule=">=", one_to_one=True, in_turn=None, optimal=False, **iou_options):
    detected, truth = case.args[0], case.args[1]
    threshold = case.kwargs.get("iou_threshold", case.args[2] if len(case.args) > 2 else 0.5)
    if optimal:
        return _dc_optimal(detected, truth, threshold)
    if in_turn:
        return _dc_in_turn(detected, truth, lambda v: v >= threshold, best=in_turn == "best")
    pairs = sorted(((_dc_iou(d, t, **iou_options), i, j) for i, d in enumerate(detected) for j, t in enumerate(truth)),
                   reverse=True)
    keep = (lambda v: v >= threshold) if rule == ">=" else (lambda v: v > threshold)
    if one_to_one is True:
        used_d, used_t = set(), set()
        for value, i, j in pairs:
            if keep(value) and i not in used_d and j not in used_t:
                used_d.add(i)
                used_t.add(j)
        tp = len(used_d)
        return tp, len(detected) - tp, len(truth) - tp
    if one_to_one == "truth":  # each true box with some detection over the threshold counts
        tp = len({j for value, _, j in pairs if keep(value)})
        return tp, max(len(detected) - tp, 0), len(truth) - tp
    tp = len({i for value, i, _ in pairs if keep(value)})
    return tp, len(detected) - tp, max(len(truth) - tp, 0)


def _dc_counts(actual):
    if isinstance(actual, (tuple, list)) and len(actual) == 3:
        return tuple(actual)
    return None


def _compare_dc(actual, expected, case):
    got = _dc_counts(actual)
    if got is None:
        return f"expected a tuple (tp, fp, fn) of three ints, got {describe(actual)}"
    if not all(isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_)) for v in got):
        return f"expected three ints (tp, fp, fn), got {got!r}: counts are whole numbers"
    if tuple(int(v) for v in got) != tuple(expected):
        return f"expected (tp, fp, fn) = {tuple(expected)}, got {tuple(int(v) for v in got)}"
    return None


def _dc_hint(label, mistake, message):
    """The hint for the matcher ``_dc_variant(**mistake)``; ``label`` names it (its mistake identifier)."""
    def hint(actual, expected, case):
        got = _dc_counts(actual)
        if got is not None and tuple(got) == _dc_variant(case, **mistake) and tuple(got) != tuple(expected):
            return message
        return None
    hint.__name__ = f"_hint_dc_{label}"
    return hint


# In this order: at the case where each mistake first fails, the ones after it may give the same counts.
# An optimal matching differs from the greedy one at a single case, where the detection-side count does too.
_DC_HINTS = [
    _dc_hint("optimal", {"optimal": True}, "your matching found a pair that the greedy rule does not: an optimal "
             "assignment (the Hungarian method) gives up the best pair to match two, which is a sound matcher, "
             "but not the one asked for. The greedy rule takes the pair of highest IoU first and never undoes "
             "it, even when that leaves a detection and a true box without a partner."),
    _dc_hint("not_one_to_one", {"one_to_one": False}, "a true box was matched by two detections: matching is one to one. Once a "
             "true box (or a detection) is in a pair, it is taken; take the pairs in decreasing IoU order."),
    _dc_hint("truth_not_one_to_one", {"one_to_one": "truth"}, "one detection was counted for two true boxes: matching "
             "is one to one. Once a detection (or a true box) is in a pair, it is taken, and tp counts pairs, not "
             "true boxes with some overlap; take the pairs in decreasing IoU order."),
    _dc_hint("overlap_not_clipped", {"clip": False}, "two boxes that do not overlap at all got an IoU above 0: when both overlap "
             "lengths are negative their product is positive. Clip each overlap length at 0 first."),
    _dc_hint("strict_threshold", {"rule": ">"}, "a pair whose IoU is exactly iou_threshold was not counted: the PASCAL rule is "
             "inclusive: a pair at the threshold matches."),
    _dc_hint("inclusive_overlap", {"inclusive": True}, "your overlap is one pixel too short: a box (x, y, w, h) covers the columns "
             "x .. x + w - 1, so its right edge, the first column after it, is x + w: the overlap runs "
             "from the larger left edge to the smaller right edge, with no extra pixel to subtract."),
    # best before first: a first-come matcher fails earlier, at a case where the other one passes.
    _dc_hint("best_in_turn", {"in_turn": "best"}, "each detection in turn took its best free true box: an early detection then "
             "takes a box that a later one matches even better, and its own second choice is left unused. "
             "Greedy matching ranks all (detection, true box) pairs by IoU first and takes them from the highest."),
    _dc_hint("first_come", {"in_turn": "first"}, "each detection took the first free true box over the threshold: an early "
             "detection then takes a box that a later one matches better, and the later one is left without. "
             "Greedy matching ranks all (detection, true box) pairs by IoU first and takes them from the highest."),
    _dc_hint("union_double_counts", {"subtract": False}, "your union is |A| + |B|, which counts the intersection twice."),
]


def _hint_dc_swapped(actual, expected, case):
    got = _dc_counts(actual)
    if got is not None and tuple(got) == (expected[0], expected[2], expected[1]) and expected[1] != expected[2]:
        return ("fp and fn are swapped: a false positive is a detection that matches nothing, a false negative "
                "a true box that no detection matches.")
    return None


def _hint_dc_rates(actual, expected, case):
    got = _dc_counts(actual)
    if got is not None and any(isinstance(v, float) for v in got) and all(0 <= v <= 1 for v in got):
        return "return the counts (tp, fp, fn), not rates: precision and recall are computed from them afterwards."
    return None


def detection_counts(student):
    """Check ``detection_counts(detected, true_boxes, iou_threshold=0.5) -> (tp, fp, fn)``."""
    truth = [(10, 10, 20, 20), (50, 10, 10, 30), (80, 60, 12, 12)]
    overlapping = [(0, 0, 20, 10), (14, 0, 20, 10)]  # two true boxes that share 6 columns
    shifted = [(10, 0, 20, 10), (24, 0, 20, 10)]  # the same, 10 px to the right
    cases = [
        Case("one exact detection of one true box", ([(10, 10, 20, 20)], [(10, 10, 20, 20)])),
        Case("a detection one pixel wider than the true box: IoU 400/420", ([(10, 10, 21, 20)], truth)),
        Case("no detection, three true boxes", ([], truth)),
        Case("two detections, no true box", ([(0, 0, 5, 5), (9, 9, 3, 3)], [])),
        Case("two detections of the same true box", ([(10, 10, 20, 20), (12, 10, 20, 20)], truth)),
        Case("diagonal neighbours 3 px apart, iou_threshold=0.01", ([(0, 0, 10, 10)], [(13, 13, 10, 10)]),
             {"iou_threshold": 0.01}),
        Case("a detection shifted by 5 px: IoU 300/500, iou_threshold=0.55", ([(15, 10, 20, 20)], truth),
             {"iou_threshold": 0.55}),
        Case("a detection half as tall inside a true box: IoU exactly 0.5", ([(10, 10, 20, 10)], truth)),
        Case("boxes that touch (no shared pixel), iou_threshold=0.01", ([(30, 10, 20, 20)], truth), {"iou_threshold": 0.01}),
        Case("a mixed frame, iou_threshold=0.3 by position",
             ([(50, 12, 10, 26), (79, 61, 12, 12), (10, 30, 20, 20), (200, 5, 8, 8)], truth, 0.3)),
        Case("detection 0 overlaps true box 0 a little and true box 1 well, detection 1 only true box 0, "
             "iou_threshold=0.3", ([(10, 0, 20, 10), (2, 0, 20, 10)], overlapping), {"iou_threshold": 0.3}),
        Case("detection 0 overlaps true box 0 best, detection 1 overlaps it better still, iou_threshold=0.3",
             ([(6, 0, 20, 10), (1, 0, 20, 10)], overlapping), {"iou_threshold": 0.3}),
        Case("one detection over the threshold with both true boxes (IoU 0.5 and 0.38), one far away, "
             "iou_threshold=0.3", ([(18, 0, 16, 10), (100, 40, 8, 8)], shifted), {"iou_threshold": 0.3}),
        Case("greedy takes detection 0 with true box 0 (IoU 0.56), which detection 1 overlaps too (0.43); "
             "detection 0 overlaps true box 1 by 0.39, iou_threshold=0.3",
             ([(16, 0, 19, 10), (2, 0, 20, 10)], shifted), {"iou_threshold": 0.3}),
    ]
    return run_check("detection_counts", student, _reference("detection_counts"), cases, compare=_compare_dc,
                     hints=[_hint_dc_rates, _hint_dc_swapped, *_DC_HINTS],
                     forbidden=[f"{_REFERENCE}.detection_counts", f"{_REFERENCE}.match_boxes",
                                f"{_REFERENCE}.score_detections", f"{_REFERENCE}.iou_matrix", f"{_REFERENCE}.box_iou"])
