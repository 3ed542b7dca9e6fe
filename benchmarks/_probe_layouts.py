"""Fault probe of issue 10: fuzzed layout texts against the parser (``fault_probe.py`` runs it).

Each text is drawn from a seeded generator: a plausible map (a wall border, walls and free
floor, a few procurement/assembly pairs), then damaged — characters replaced by junk (a lone
``\\r``, ``\\x0b``, ``\\x0c``, ``\\x85``, ``\\u2028``, a BOM in the middle, ``?``, ``é``, NUL...),
inserted or deleted, rows dropped or repeated, rows ended by ``\\n``, ``\\r\\n`` or one of the
separators that ``str.splitlines`` would (wrongly) split at, a leading BOM, trailing blank
lines.  One text in five goes through a file and :func:`load_layout`, some with bytes that
are not UTF-8.

Outcomes of a text:

- accepted: a :class:`Layout` that must round-trip (``parse_layout(layout.to_text())``
  equals it, and ``to_text()`` is the input with its line ends normalised), and a
  :class:`FactoryDomain` built from it must plan (value iteration's greedy policy completes
  the task from every start state) — otherwise it is *silent wrong*;
- a :class:`LayoutError` naming a line and a column inside the text (and the file, for a
  file) — *errors naming position*; one that names no position must be about the whole map
  (empty, no points) — *whole-map errors*; one whose position lies outside the text, or
  that does not name the file, is *silent wrong* too (it misleads);
- any other exception is a *crash*.

    python benchmarks/_probe_layouts.py [--layouts 500] [--seed 0]
"""

from __future__ import annotations

import argparse
import string
import tempfile
import warnings
from pathlib import Path

import numpy as np

from bayes_featsel.domains.factory import FactoryDomain, LayoutError, load_layout, parse_layout
from bayes_featsel.rl import evaluate_greedy, value_iteration

#: Characters that are no symbol of the legend, separators ``str.splitlines`` splits at first.
JUNK = ("\r", "\x0b", "\x0c", "\x1c", "\x1d", "\x1e", "\x85", "\u2028", "\u2029", "\ufeff",
        "?", " ", "\t", "é", "\x00", "0", "@", "~")  # fmt: skip
#: Row ends: the two the parser accepts, then the ones it must treat as cells.
ENDS = ("\n", "\r\n", "\r", "\x0b", "\x0c", "\x85", "\u2028", "\u2029", "\x1c")
WHOLE_MAP = ("the map is empty", "the map has no procurement or assembly points",
             "the map has no free cells")  # fmt: skip


def _plausible(rng: np.random.Generator) -> list[list[str]]:
    rows, cols = int(rng.integers(1, 9)), int(rng.integers(1, 11))
    grid = np.where(rng.random((rows, cols)) < 0.12, "#", ".").astype(object)
    if rng.random() < 0.7 and rows > 2 and cols > 2:
        grid[[0, -1], :] = "#"
        grid[:, [0, -1]] = "#"
    k = int(rng.choice(5, p=[0.1, 0.3, 0.3, 0.2, 0.1]))
    cells = rng.permutation(rows * cols)[: 2 * k]
    for i, cell in enumerate(cells):
        letter = string.ascii_lowercase[i // 2]
        grid.flat[cell] = letter if i % 2 == 0 else letter.upper()
    if k and rng.random() < 0.15:  # a gap in the types, or a letter twice
        grid.flat[int(rng.integers(rows * cols))] = str(rng.choice(list("cCdDaAzZ")))
    return [list(row) for row in grid]


def random_text(rng: np.random.Generator) -> str:
    """One fuzzed layout text."""
    rows = _plausible(rng)
    for _ in range(int(rng.choice(4, p=[0.45, 0.3, 0.15, 0.1]))):
        kind = int(rng.integers(5))
        if not rows:
            break
        r = int(rng.integers(len(rows)))
        row = rows[r]
        pos = int(rng.integers(len(row) + 1))
        junk = str(rng.choice(JUNK)) if rng.random() < 0.7 else str(rng.choice(list("#.aA")))
        if kind == 0 and row:
            row[min(pos, len(row) - 1)] = junk
        elif kind == 1:
            row.insert(pos, junk)
        elif kind == 2 and row:
            del row[min(pos, len(row) - 1)]
        elif kind == 3:
            del rows[r]
        else:
            rows.insert(r, list(row))
    ends = [str(rng.choice(ENDS[:2], p=[0.75, 0.25])) if rng.random() < 0.93
            else str(rng.choice(ENDS[2:])) for _ in rows]  # fmt: skip
    text = "".join("".join(row) + end for row, end in zip(rows, ends, strict=True))
    if rng.random() < 0.2 and text:
        text = text.removesuffix(ends[-1])  # no final row end
    if rng.random() < 0.1:
        text += str(rng.choice(["\n", "  \n", "\t\n\n", "\r\n\r\n", " "]))
    if rng.random() < 0.1:
        text = "\ufeff" + text
    return text


def normalised(text: str) -> str:
    """The text as ``Layout.to_text`` writes it: rows end at "\\n", no BOM, no blank tail."""
    *lines, last = text.removeprefix("\ufeff").split("\n")
    lines = [line.removesuffix("\r") for line in lines] + [last]
    while lines and not lines[-1].strip(" \t"):
        lines.pop()
    return "".join(line + "\n" for line in lines)


def _plans(layout) -> bool:
    domain = FactoryDomain(layout, list(range(min(layout.n_types, 2))))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        Q = value_iteration(domain)
    return bool(evaluate_greedy(domain, Q).completed.all())


def classify(text: str, *, data: bytes | None = None, folder: Path | None = None) -> str:
    """Classify one text: "accepted", "named", "whole-map", "crash" or "silent-wrong".

    With ``data`` (the bytes of a file; ``folder`` to write it in), the text goes through
    :func:`load_layout` instead of :func:`parse_layout`.
    """
    path = None
    try:
        if data is not None:
            path = folder / "map.txt"
            path.write_bytes(data)
            layout = load_layout(path)
        else:
            layout = parse_layout(text)
    except LayoutError as err:
        if path is not None and not str(err).startswith(f"{path}: "):
            return "silent-wrong"
        if err.line is None:
            return "whole-map" if err.message in WHOLE_MAP else "silent-wrong"
        lines = (data.decode("utf-8", "replace") if data is not None else text).split("\n")
        lines[0] = lines[0].removeprefix("\ufeff")
        inside = 1 <= err.line <= len(lines) and 1 <= err.column <= len(lines[err.line - 1]) + 1
        return "named" if inside and err.column is not None else "silent-wrong"
    except Exception:  # noqa: BLE001 - anything else is what the probe counts
        return "crash"
    try:
        ok = parse_layout(layout.to_text()) == layout and layout.to_text() == normalised(text)
        ok = ok and _plans(layout)
    except Exception:  # noqa: BLE001
        return "silent-wrong"
    return "accepted" if ok else "silent-wrong"


def probe(*, layouts: int = 500, seed: int = 0) -> list[dict]:
    """Parse ``layouts`` fuzzed texts (a fifth of them from files); one row of outcomes.

    Returns
    -------
    list of dict
        One row: ``kind`` "fuzzed layouts", ``tried``, ``accepted``, ``crashes``,
        ``silent_wrong``, ``errors_naming_position``, ``errors_whole_map``, ``from_files``
        and ``not_utf8`` (files with bytes that are not UTF-8).
    """
    rng = np.random.default_rng(seed)
    counts = dict.fromkeys(("accepted", "named", "whole-map", "crash", "silent-wrong"), 0)
    files = not_utf8 = 0
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(layouts):
            text = random_text(rng)
            data = None
            if rng.random() < 0.2:
                files += 1
                data = text.encode("utf-8")
                if rng.random() < 0.5:
                    bad = [b"\xff", b"\xc3", b"\xe2\x82", b"\x80", b"\xed\xa0\x80"]
                    at = int(rng.integers(len(data) + 1))
                    data = data[:at] + bad[int(rng.integers(len(bad)))] + data[at:]
                    not_utf8 += 1
            counts[classify(text, data=data, folder=Path(tmp))] += 1
    return [
        {
            "kind": "fuzzed layouts",
            "tried": layouts,
            "accepted": counts["accepted"],
            "crashes": counts["crash"],
            "silent_wrong": counts["silent-wrong"],
            "errors_naming_position": counts["named"],
            "errors_whole_map": counts["whole-map"],
            "from_files": files,
            "not_utf8": not_utf8,
        }
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--layouts", type=int, default=500)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    for row in probe(layouts=args.layouts, seed=args.seed):
        print(row)


if __name__ == "__main__":
    main()
