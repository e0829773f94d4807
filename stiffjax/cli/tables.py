"""CSV files in and out: rows with a header, ``#`` comments, cells as text; grouping by object.

A row read is a dict of its cells (stripped text) plus ``"_row"``, its line
number in the file, which every error about it names.
"""

from __future__ import annotations

import csv
import io

import numpy as np

from .errors import CliError


def read_table(path: str, required: list[str]) -> list[dict]:
    """The data rows of a CSV file whose header has at least the ``required`` columns.

    Blank lines and ``#`` comment lines are skipped (line numbers still count them).
    """
    try:
        f = open(path, newline="")
    except OSError as e:
        raise CliError(f"{path}: cannot open ({e.strerror}).") from None
    with f:
        lines = [
            (i + 1, line)
            for i, line in enumerate(f)
            if line.strip() and not line.lstrip().startswith("#")
        ]
    if not lines:
        raise CliError(
            f"{path}: the file is empty; expected a header row with columns {','.join(required)}."
        )
    reader = csv.reader([line for _, line in lines])
    header = [h.strip() for h in next(reader)]
    missing = [c for c in required if c not in header]
    if missing:
        raise CliError(
            f"{path}: row {lines[0][0]}: missing column(s) {','.join(missing)} in header "
            f"{','.join(header)}; expected columns {','.join(required)}."
        )
    rows = []
    for (lineno, _), values in zip(lines[1:], reader):
        if len(values) != len(header):
            raise CliError(f"{path}: row {lineno}: {len(values)} cells for {len(header)} columns.")
        rows.append({"_row": lineno, **{h: v.strip() for h, v in zip(header, values)}})
    if not rows:
        raise CliError(f"{path}: no data rows after the header.")
    return rows


def where(path: str, row: dict, label=None) -> str:
    """``"PATH: row N: "`` (and ``"object 'X': "`` when a label is given), an error's prefix."""
    return f"{path}: row {row['_row']}: " + ("" if label is None else f"object {label!r}: ")


def cell_float(path: str, row: dict, col: str, label=None) -> float:
    """A cell as a finite number; errors name the row (and ``label``'s object)."""
    text = row[col]
    try:
        v = float(text)
    except ValueError:
        raise CliError(
            f"{where(path, row, label)}column {col} is {text!r}, not a number."
        ) from None
    if not np.isfinite(v):
        raise CliError(f"{where(path, row, label)}column {col} is {text!r}; use finite readings.")
    return v


def object_cells(path: str, rows: list[dict], label=None) -> list:
    """Rows' ``dF``, ``dtheta`` cells as numbers -> a :class:`~stiffjax.cli.readings.Raw` per
    row; errors name the row (and ``label``'s object)."""
    from .readings import Raw

    return [
        Raw(
            where(path, r, label),
            f"row {r['_row']}",
            cell_float(path, r, "dF", label),
            cell_float(path, r, "dtheta", label),
        )
        for r in rows
    ]


def group_by_object(path: str, rows: list[dict], keep: str = "each press"):
    """Rows with an ``object`` column -> (labels in file order, {label: [row, ...]}).

    The rows of one object must be together (an object met again later is
    an error); ``keep`` says which order the fix keeps.
    """
    order, groups = [], {}
    for r in rows:
        label = r["object"]
        if label not in groups:
            order.append(label)
            groups[label] = []
        elif order[-1] != label:
            raise CliError(
                f"{path}: row {r['_row']}: rows of object {label!r} are not together; "
                f"sort the file by object, keeping {keep} in order."
            )
        groups[label].append(r)
    return order, groups


def csv_text(header: list[str], rows) -> str:
    """Rows of cells as CSV text (``\\n`` line ends) under ``header``."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    w.writerows(rows)
    return buf.getvalue()
