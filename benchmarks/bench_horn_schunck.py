"""Horn-Schunck side by side: speed against Farneback and DIS, the robust variant's defaults by leave-one-out.

Run by hand (not a test): ``.venv/bin/python benchmarks/bench_horn_schunck.py [--quick] [--repeat N]
[--middlebury DIR]``.

1. 100 Jacobi iterations of ``motionlab.flow.horn_schunck`` (levels=1, float32 and float64) on a
   640x480 pair (Middlebury Grove2, or a generated pair without the data), against
   ``cv2.calcOpticalFlowFarneback`` (its usual parameters) on the same pair, their runs interleaved
   (target: at most 5x Farneback's time).
2. Per Middlebury training pair: ``robust_horn_schunck`` (its defaults, and with ``finest_warps=1``),
   the quadratic pyramid ``horn_schunck(levels="auto")`` (its defaults: SOR, 8 sweeps per warp, the
   cv2.remap warp) and the same with ``solver="jacobi"`` (100 iterations per warp, the B-spline warp:
   notebook 04's scheme), against ``cv2.DISOpticalFlow`` (medium preset), their runs interleaved, as
   ratios to DIS's time (targets: at most 10x).
3. Leave-one-out: a small grid of ``robust_horn_schunck``'s parameters (:data:`GRID`) is run on
   Middlebury's 8 training sequences, the generated sequences of ``bench_accuracy.py`` and notebook
   04's occlusion and lighting scenes; for each sequence, the grid point with the lowest mean EPE
   over the *other* sequences is scored on it. The mean of those held-out EPEs is the LOO figure,
   set against the peers' (DIS medium, Farneback, skimage ILK and TV-L1, their defaults, no
   tuning) on the same sequences. OpenCV's TV-L1 (``cv2.optflow``) is not in the installed
   opencv-python-headless; skimage's TV-L1 stands in.
4. Contrast invariance: the flow of ``(c I1, c I2)`` against that of ``(I1, I2)`` for
   c in :data:`CONTRASTS`, as the mean EPE between the two flows over the mean flow magnitude.
"""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np
from scipy import ndimage

import _harness as harness
import bench_accuracy as accuracy
from motionlab.data import sequences
from motionlab.flow import flow_errors, horn_schunck, robust_horn_schunck
from motionlab.flow.horn_schunck import ROBUST_DEFAULTS

DATA = Path(os.environ.get("MIDDLEBURY_DIR", accuracy.DEFAULT_MIDDLEBURY))

#: The quadratic pyramid as notebook 04 runs it: the Jacobi iteration, 100 per warp, the B-spline warp.
JACOBI_QUADRATIC = dict(levels="auto", solver="jacobi")
#: The robust variant's speed option: one warp (one weight update) at the finest level.
FAST_ROBUST = dict(finest_warps=1)
#: The contrast factors: the issue's powers of two (exact in floating point) and two that are not.
CONTRASTS = (0.25, 0.3, 0.5, 2.0, 3.7, 4.0)

#: The leave-one-out grid: each point overrides ROBUST_DEFAULTS. A first exploration (on the same sequences, so
#: this grid is itself chosen in sample) found the pyramid scale 0.5 worse than 0.65, epsilon 0.1 and
#: smoothness 4 or 8 worse than the values kept here, and a local-contrast normalisation no help.
PREPROCESSING = {"raw": dict(texture=0.0, structure_weight=0.0),
                 "texture + 0.25 structure": dict(texture=1.0, texture_sigma=2.0, structure_weight=0.25)}
GRID = [dict(smoothness=lam, epsilon=eps, data_epsilon=eps, normalize=normalize, gradient_weight=gamma, **pre)
        for lam in (1.0, 2.0) for eps in (0.003, 0.01) for normalize in ("both", "each") for gamma in (0.0, 1.0)
        for pre in PREPROCESSING.values()]

PEERS = ["skimage ILK", "skimage TV-L1", "cv2 Farneback", "cv2 DIS medium"]


def speed_pair():
    """Grove2 (640x480) when the data is there, else a generated 640x480 pair."""
    if (DATA / "other-data" / "Grove2").is_dir():
        frames = [cv2.imread(str(DATA / "other-data" / "Grove2" / f"frame1{k}.png"), cv2.IMREAD_GRAYSCALE)
                  for k in (0, 1)]
        return "Middlebury Grove2", frames[0], frames[1]
    pair = sequences.translation(size=(480, 640), shift=(0.6, 0.3), quantize=True)
    return "generated translation", pair.frame1, pair.frame2


def notebook_scenes() -> list[tuple[str, object]]:
    """Notebook 04's occlusion and lighting scenes, built as the notebook builds them."""
    return [("occlusion (notebook 04), 128x128", sequences.moving_square()),
            ("lighting +10% (notebook 04), 128x128", sequences.translation(brightness=1.1))]


def cases(quick: bool = False) -> list[tuple[str, np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]]:
    """(name, frame1, frame2, truth, valid): Middlebury's training pairs, the generated ones, notebook 04's."""
    found = [(name, f1, f2, truth, None) for name, f1, f2, truth in accuracy.middlebury(DATA, quick)] \
        if DATA.is_dir() else []
    pairs = accuracy.generated(quick) + notebook_scenes()
    return found + [(label, p.frame1, p.frame2, p.flow, p.valid) for label, p in pairs]


def _epe(U, V, truth, valid) -> float:
    return flow_errors(U, V, truth, valid)["epe"]


def grid_errors(the_cases, grid) -> np.ndarray:
    """EPE of ``robust_horn_schunck(**point)`` per grid point (rows) and sequence (columns)."""
    return np.array([[_epe(*robust_horn_schunck(f1, f2, **point), truth, valid)
                      for _, f1, f2, truth, valid in the_cases] for point in grid])


def leave_one_out(errors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per sequence: the held-out EPE of the grid point best on the others, and that point's index."""
    n = errors.shape[1]
    chosen = np.array([int(np.argmin(np.delete(errors, k, axis=1).mean(axis=1))) for k in range(n)])
    return errors[chosen, np.arange(n)], chosen


def _describe(point: dict) -> str:
    pre = next((name for name, p in PREPROCESSING.items() if all(point.get(k) == v for k, v in p.items())),
               f"texture {point.get('texture')}, structure {point.get('structure_weight')}")
    return (f"smoothness {point['smoothness']:g}, epsilon {point['epsilon']:g}, normalize {point['normalize']}, "
            f"gradient {point['gradient_weight']:g}, {pre}")


def loo_table(quick: bool = False):
    """The leave-one-out table, its targets, and the in-sample best point."""
    the_cases = cases(quick)
    grid = GRID[:4] if quick else GRID
    errors = grid_errors(the_cases, grid)
    held_out, chosen = leave_one_out(errors)
    funcs = accuracy.methods()
    peers = {m: np.array([_epe(*funcs[m](f1, f2), truth, valid) for _, f1, f2, truth, valid in the_cases])
             for m in PEERS}
    defaults = np.array([_epe(*robust_horn_schunck(f1, f2), truth, valid) for _, f1, f2, truth, valid in the_cases])
    quadratic = np.array([_epe(*horn_schunck(f1, f2, levels="auto"), truth, valid)
                          for _, f1, f2, truth, valid in the_cases])
    names = [c[0] for c in the_cases]
    headers = ["sequence", "robust, LOO (held out)", "point chosen without it", "robust, defaults",
               "HS pyramid (defaults)"] + PEERS
    rows = []
    for k, name in enumerate(names):
        rows.append([name, f"{held_out[k]:.3f}", _describe(grid[chosen[k]]), f"{defaults[k]:.3f}",
                     f"{quadratic[k]:.3f}"] + [f"{peers[m][k]:.3f}" for m in PEERS])
    rows.append(["**mean**", f"**{held_out.mean():.3f}**", "", f"{defaults.mean():.3f}", f"{quadratic.mean():.3f}"]
                + [f"{peers[m].mean():.3f}" for m in PEERS])
    in_sample = int(np.argmin(errors.mean(axis=1)))
    table = (f"Leave-one-out over {len(names)} sequences: mean EPE, px; the grid has {len(grid)} points "
             "(smoothness x epsilon x normalisation x gradient constancy x preprocessing); for each sequence the "
             "point with the lowest mean EPE on the other sequences is scored on it. 'robust, defaults' is `ROBUST_DEFAULTS` "
             f"({_describe(dict(ROBUST_DEFAULTS))}), chosen in sample; the grid point best in sample is "
             f"{_describe(grid[in_sample])}, mean {errors[in_sample].mean():.3f}.\n\n"
             + harness.md_table(headers, rows, "lrlrr" + "r" * len(PEERS)))
    best_peer = min(PEERS, key=lambda m: peers[m].mean())
    targets = [harness.target("robust HS: leave-one-out mean EPE better than every peer's (issue 24)",
                              "LOO mean < DIS, Farneback, ILK, TV-L1 on the same sequences",
                              f"LOO {held_out.mean():.3f} px; best peer {best_peer} {peers[best_peer].mean():.3f}",
                              bool(held_out.mean() < min(p.mean() for p in peers.values())))]
    lighting = next(k for k, n in enumerate(names) if n.startswith("lighting"))
    best_light = min(PEERS, key=lambda m: peers[m][lighting])
    ratio = defaults[lighting] / peers[best_light][lighting]
    targets.append(harness.target("robust HS on notebook 04's lighting scene within 1.5x of the best peer (issue 24)",
                                  "EPE robust / best peer's <= 1.5",
                                  f"{ratio:.2f}x ({defaults[lighting]:.3f} vs {best_light} "
                                  f"{peers[best_light][lighting]:.3f} px; LOO {held_out[lighting]:.3f})", ratio <= 1.5))
    middlebury = [k for k, n in enumerate(names) if n in accuracy.MIDDLEBURY_SEQUENCES]
    if middlebury:
        mean = defaults[middlebury].mean()
        targets.append(harness.target("robust HS: Middlebury training mean EPE <= 0.374 (issue 24)",
                                      "mean EPE over the 8 training pairs <= 0.374",
                                      f"{mean:.3f} px at the defaults (LOO {held_out[middlebury].mean():.3f}; "
                                      f"quadratic pyramid, its defaults, {quadratic[middlebury].mean():.3f})"
                                      + (" (quick)" if quick else ""), mean <= 0.374))
    return table, targets


def contrast_table(quick: bool = False):
    """The flow's relative change when both frames are multiplied by c."""
    pairs = [("rotating photo", sequences.rotation(size=(120, 160) if quick else (240, 320), degrees=1.0))]
    if (DATA / "other-data" / "RubberWhale").is_dir():
        f = [cv2.imread(str(DATA / "other-data" / "RubberWhale" / f"frame1{k}.png"), cv2.IMREAD_GRAYSCALE)
             for k in (0, 1)]
        pairs.append(("Middlebury RubberWhale", type("P", (), dict(frame1=f[0], frame2=f[1]))))
    factors = CONTRASTS
    methods = {"robust_horn_schunck": robust_horn_schunck,
               "horn_schunck(levels='auto')": lambda a, b: horn_schunck(a, b, levels="auto")}
    rows, worst = [], 0.0
    for label, pair in pairs:
        I1, I2 = np.asarray(pair.frame1, np.float64), np.asarray(pair.frame2, np.float64)
        for name, method in methods.items():
            U, V = method(I1, I2)
            magnitude = float(np.mean(np.hypot(U, V)))
            changes = []
            for c in factors:
                Uc, Vc = method(c * I1, c * I2)
                changes.append(float(np.mean(np.hypot(Uc - U, Vc - V))) / magnitude)
            if name == "robust_horn_schunck":
                worst = max(worst, max(changes))
            rows.append([label, name] + [f"{x:.2e}" for x in changes])
    table = ("Contrast invariance: the flow of (c I1, c I2) against that of (I1, I2), mean EPE between the two "
             "flows / mean flow magnitude (the test `tests/test_horn_schunck.py` asserts < 1% for the robust "
             "variant)\n\n" + harness.md_table(["pair", "method"] + [f"c = {c:g}" for c in factors], rows, "ll" + "r" * len(factors)))
    target = harness.target("robust HS: contrast invariance (issue 24)",
                            f"relative flow change < 1% for c in {{{', '.join(f'{c:g}' for c in factors)}}}",
                            f"at most {worst:.1e}",
                            worst < 0.01)
    return table, target


KEYS = ("dis", "robust", "robust_fast", "quadratic", "jacobi")


def boundary_errors() -> dict:
    """Mean EPE within 4 px of the edge of notebook 04's occlusion scene (the moving square), robust HS at its
    defaults and with finest_warps=1."""
    pair = sequences.moving_square()
    square = np.hypot(pair.flow[..., 0], pair.flow[..., 1]) > 0
    edge = pair.valid & ndimage.binary_dilation(square, iterations=4) & ~ndimage.binary_erosion(square, iterations=4)
    return {label: _epe(*robust_horn_schunck(pair.frame1, pair.frame2, **options), pair.flow, edge)
            for label, options in (("defaults", {}), ("finest_warps=1", FAST_ROBUST))}


def middlebury_speed(repeat: int, quick: bool = False):
    """Per Middlebury pair: robust, quadratic pyramid and its fast options against DIS medium, interleaved."""
    found = accuracy.middlebury(DATA, quick) if DATA.is_dir() else []
    if not found:
        pair = sequences.translation(size=(480, 640), shift=(2.6, 1.3), quantize=True)
        found = [("generated translation", pair.frame1, pair.frame2, None)]
    dis = cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_MEDIUM)
    totals = dict.fromkeys(KEYS, 0.0)
    speed, rows = [], []
    for name, f1, f2, _ in found:
        contenders = {"dis": lambda: dis.calc(f1, f2, None),
                      "robust": lambda: robust_horn_schunck(f1, f2),
                      "robust_fast": lambda: robust_horn_schunck(f1, f2, **FAST_ROBUST),
                      "quadratic": lambda: horn_schunck(f1, f2, levels="auto"),
                      "jacobi": lambda: horn_schunck(f1, f2, **JACOBI_QUADRATIC)}
        timings, _ = harness.race(contenders, repeat=repeat)
        for key in totals:
            totals[key] += timings[key].median
        size = f"Middlebury {name}, {f1.shape[1]}x{f1.shape[0]}"
        speed.append(harness.speed_row("Horn-Schunck vs DIS medium", "robust_horn_schunck (defaults)",
                                       timings["robust"], "cv2.DISOpticalFlow (medium)", timings["dis"], size,
                                       f"OpenCV on {cv2.getNumThreads()} thread(s)"))
        rows.append([name] + [harness.ms(timings[k].median) for k in KEYS]
                    + [f"{timings[k].median / timings['dis'].median:.1f}x" for k in KEYS[1:]])
    rows.append(["**total**"] + [harness.ms(totals[k]) for k in KEYS]
                + [f"**{totals[k] / totals['dis']:.1f}x**" for k in KEYS[1:]])
    table = ("Horn-Schunck against DIS medium per Middlebury pair (median of the interleaved runs, ms; ratio = our "
             "time / DIS's). 'quadratic' is `horn_schunck(levels='auto')`, its defaults (SOR, 8 sweeps per warp, "
             "the cv2.remap warp); 'Jacobi' is `horn_schunck(levels='auto', solver='jacobi')` (100 iterations per "
             "warp, the B-spline warp: notebook 04's scheme); 'robust, 1 fine warp' is "
             "`robust_horn_schunck(finest_warps=1)`\n\n"
             + harness.md_table(["pair", "DIS ms", "robust ms", "robust, 1 fine warp ms", "quadratic ms", "Jacobi ms",
                                 "robust / DIS", "robust, 1 fine warp / DIS", "quadratic / DIS", "Jacobi / DIS"],
                                rows, "lrrrrrrrrr"))

    def epes(method, options):
        return [_epe(*method(f1, f2, **options), truth, None) for _, f1, f2, truth in found if truth is not None]

    quadratic_epe, jacobi_epe = epes(horn_schunck, dict(levels="auto")), epes(horn_schunck, JACOBI_QUADRATIC)
    robust_fast_epe = epes(robust_horn_schunck, FAST_ROBUST)
    edge = boundary_errors()
    targets = [harness.target("robust HS <= 10x DIS medium's time per Middlebury pair (issue 24)",
                              "total robust time / total DIS time <= 10 (defaults)",
                              f"{totals['robust'] / totals['dis']:.1f}x; with finest_warps=1 "
                              f"{totals['robust_fast'] / totals['dis']:.1f}x"
                              + (f" (its Middlebury mean EPE {np.mean(robust_fast_epe):.3f} px" if robust_fast_epe
                                 else " (") + f"; within 4 px of the occlusion scene's edge {edge['finest_warps=1']:.3f} "
                              f"against {edge['defaults']:.3f} px at the defaults)",
                              totals["robust"] / totals["dis"] <= 10),
               harness.target("quadratic HS pyramid <= 10x DIS medium's time per Middlebury pair (issue 24)",
                              "total time / DIS's <= 10 (defaults)",
                              f"defaults (SOR) {totals['quadratic'] / totals['dis']:.1f}x"
                              + (f", Middlebury mean EPE {np.mean(quadratic_epe):.3f} px" if quadratic_epe else "")
                              + f"; solver='jacobi' {totals['jacobi'] / totals['dis']:.1f}x"
                              + (f", {np.mean(jacobi_epe):.3f} px" if jacobi_epe else ""),
                              totals["quadratic"] / totals["dis"] <= 10,
                              "solver='jacobi', notebook 04's scheme, is not held to it")]
    return speed, table, targets


def rows(quick: bool = False, repeat: int | None = None, loo: bool = True) -> dict:
    """The speed races, the leave-one-out table and the contrast test, as rows for ``benchmarks/run_all.py``."""
    repeat = repeat or (3 if quick else 7)
    name, I1, I2 = speed_pair()
    contenders = {"farneback": lambda: cv2.calcOpticalFlowFarneback(I1, I2, None, 0.5, 3, 15, 3, 5, 1.2, 0),
                  "hs32": lambda: horn_schunck(I1, I2, num_iter=100),
                  "hs64": lambda: horn_schunck(I1, I2, num_iter=100, dtype=np.float64)}
    timings, _ = harness.race(contenders, repeat=repeat)
    size = f"{name}, {I1.shape[1]}x{I1.shape[0]}, 100 iterations"
    speed = [harness.speed_row("Horn-Schunck vs Farneback", "horn_schunck (float32)", timings["hs32"],
                               "cv2.calcOpticalFlowFarneback", timings["farneback"], size,
                               f"OpenCV on {cv2.getNumThreads()} thread(s)"),
             harness.speed_row("Horn-Schunck vs Farneback", "horn_schunck (float64)", timings["hs64"],
                               "cv2.calcOpticalFlowFarneback", timings["farneback"], size)]
    ratio = timings["hs32"].median / timings["farneback"].median
    targets = [harness.target("Horn-Schunck 100 iterations at 640x480 <= 5x Farneback (unit 4)", "our time / Farneback's <= 5",
                              f"{ratio:.2f}x (float32; float64 "
                              f"{timings['hs64'].median / timings['farneback'].median:.2f}x)", ratio <= 5)]
    more_speed, speed_block, speed_targets = middlebury_speed(max(1, repeat // 2), quick)
    tables = [speed_block]
    targets += speed_targets
    contrast, contrast_target = contrast_table(quick)
    tables.append(contrast)
    targets.append(contrast_target)
    if loo:
        table, loo_targets = loo_table(quick)
        tables.append(table)
        targets += loo_targets
    return harness.result(speed + more_speed, tables=tables, targets=targets)


def main(argv=None) -> None:
    harness.command_line(rows, __doc__, [(("--repeat",), dict(type=int, default=None))], argv)


if __name__ == "__main__":
    main()
