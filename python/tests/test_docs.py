"""The examples of the docs run and print what they show.

docs/python.md: each ```python cell is executed in one namespace and its output compared
with the ```text cell after it. Table columns named after scipy may differ by 2 % (its
CG's dot products depend on the BLAS build), the solution-difference column only has to
stay below 1e-8; everything else must match exactly. The package docstring: doctest."""

import contextlib
import io
import re
from pathlib import Path

DOC = Path(__file__).resolve().parents[2] / "docs" / "python.md"
CELL = re.compile(r"```python\n(.*?)```\n\n```text\n(.*?)```", re.S)


def cells():
    pairs = CELL.findall(DOC.read_text(encoding="utf-8"))
    assert len(pairs) >= 3, f"{DOC}: expected code cells each followed by its output"
    return pairs


def same_cell(column, got, want):
    if got == want:
        return True
    if "scipy" in column:
        g, w = int(got), int(want)
        return abs(g - w) <= 0.02 * w
    if "‖" in column:
        return float(got) < 1e-8 and float(want) < 1e-8
    return False


def compare(got, want):
    got_lines, want_lines = got.splitlines(), want.splitlines()
    assert len(got_lines) == len(want_lines), f"printed\n{got}\nthe page shows\n{want}"
    header = None
    for g, w in zip(got_lines, want_lines):
        if not w.startswith("|"):
            assert g == w
            continue
        gs, ws = g.strip("|").split("|"), w.strip("|").split("|")
        header = header or [c.strip() for c in ws]
        assert len(gs) == len(ws), (g, w)
        for column, gc, wc in zip(header, gs, ws):
            assert same_cell(column, gc.strip(), wc.strip()), f"column {column!r}: printed\n{g}\nthe page shows\n{w}"


def test_the_example_prints_what_the_page_shows():
    namespace = {}
    for code, shown in cells():
        out = io.StringIO()
        with contextlib.redirect_stdout(out):
            exec(compile(code, str(DOC), "exec"), namespace)
        compare(out.getvalue(), shown)


def test_the_package_docstring_example():
    import doctest

    import krylov_recycle

    result = doctest.testmod(krylov_recycle)
    assert result.attempted > 0 and result.failed == 0, result
