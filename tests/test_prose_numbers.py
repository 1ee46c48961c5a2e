"""Every number the prose states about a result is one the notebook computes (issue 14).

A decimal number in a markdown cell of solutions/ must appear, at the digits written, among the
numbers of that notebook's code or text outputs: some number there, rounded to the prose's
decimals, reads the same. Constants with nowhere else to live are allowed below, each with its
reason.
"""

import re
from pathlib import Path

import nbformat
import pytest

SOLUTIONS = Path(__file__).resolve().parents[1] / "solutions"
NOTEBOOKS = sorted(SOLUTIONS.glob("*.ipynb"))

DECIMAL = re.compile(r"(?<![\w.])(\d+\.\d+)(?![\w.]*\d)")
ANY_NUMBER = re.compile(r"\d+(?:\.\d+)?(?:[eE][-+]?\d+)?")

# notebook -> {number as written: why it has no output to come from}
ALLOWED = {
    "00_getting_started": {
    },

    "01_differential_motion": {
    },

    "02_differential_filters": {
    },

    "03_lucas_kanade": {
    },

    "04_horn_schunck": {
    },

    "05_kalman_filter": {
    },

    "06_applications": {
    },
}


def _text(value) -> str:
    return value if isinstance(value, str) else "".join(value)


def haystack(cells) -> list[str]:
    """Every number in the notebook's code and text outputs."""
    texts = []
    for cell in cells:
        if cell.cell_type != "code":
            continue
        texts.append(_text(cell.source))
        for output in cell.get("outputs", []):
            texts.append(_text(output.get("text", "")))
            for kind in ("text/plain", "text/markdown", "text/latex"):
                texts.append(_text(output.get("data", {}).get(kind, "")))
    return ANY_NUMBER.findall("\n".join(texts))


def computed(written: str, numbers: list[str]) -> bool:
    decimals = len(written.split(".")[1])
    for number in numbers:
        try:
            value = float(number)
        except ValueError:
            continue
        if f"{value:.{decimals}f}" == written or f"{-value:.{decimals}f}" == written:
            return True
    return False


def stated_numbers(cells) -> list[tuple[int, str]]:
    found = []
    for i, cell in enumerate(cells):
        if cell.cell_type == "markdown":
            found += [(i, n) for n in DECIMAL.findall(_text(cell.source))]
    return found


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_every_stated_number_is_computed(path):
    cells = nbformat.read(path, as_version=4).cells
    numbers = haystack(cells)
    allowed = ALLOWED.get(path.stem, {})
    missing = [f"cell {i}: {n}" for i, n in stated_numbers(cells) if n not in allowed and not computed(n, numbers)]
    assert not missing, f"{path.name}: numbers in the prose that no code or output gives: {', '.join(missing)}"


def test_every_allowed_number_is_still_stated():
    for path in NOTEBOOKS:
        stated = {n for _, n in stated_numbers(nbformat.read(path, as_version=4).cells)}
        stale = set(ALLOWED.get(path.stem, {})) - stated
        assert not stale, f"{path.name}: allow-list entries no longer in the prose: {sorted(stale)}"


def test_the_rule_catches_a_typed_number_and_accepts_a_rounded_one():
    assert computed("3.95", ["3.946"])
    assert not computed("4.7", ["3.946", "4.135", "3.823"])
    assert computed("0.01", ["0.0104"]) and not computed("0.01", ["10.01"])
