"""What the commands print or write: result records, tables, the small Fig. 6, and where
they go (stdout, or a file written atomically)."""

from __future__ import annotations

import json
import math
import sys

from ..io import atomic_write_bytes
from ..status import STATUS_TEXT, Status, describe_status
from .errors import CliError, warn
from .tables import csv_text

# theta0: the joint's position at contact (a bag's press; empty for a CSV file), theta_T the
# joint command theta0 + direction x dtheta; dtheta_std the standard deviation of dtheta
# (stiffjax.cli.uncertainty); refused: why a press was skipped (its row is empty)
CONTACT_COLUMNS = ["theta0", "theta0_std", "theta_T", "dtheta_std"]
OBJECT_COLUMNS = [
    "object",
    "dtheta",
    "dp",
    "column",
    "novel",
    "status",
    "flags",
    *CONTACT_COLUMNS,
    "refused",
]
STREAM_COLUMNS = [
    "object",
    "umbral",
    "target_dF",
    "dtheta",
    "dp",
    "column",
    "novel",
    "pressed",
    "learned",
    "learn_refused",
    "extended_dF",
    "map_size",
    "status",
    "flags",
    "measured_dtheta",
    "error_percent",
    *CONTACT_COLUMNS,
]
FIG6_COLUMNS = [
    "umbral_percent",
    "objects",
    "novel",
    "learned",
    "map_size",
    "dropped",
    "measured",
    "error_percent_median",
    "error_percent_p95",
    "error_percent_max",
]


def flags(status: int) -> str:
    """The names of a status bitfield's bits, joined by ``|`` (empty when ok)."""
    return "|".join(name for bit, name in STATUS_TEXT.items() if status & bit)


def finite(v):
    """A float, or None (JSON null, an empty CSV cell) for NaN or inf: never a NaN printed."""
    v = float(v)
    return v if math.isfinite(v) else None


def checked_status(status: int, *values) -> int:
    """``status`` with :attr:`Status.NONFINITE` set when any of ``values`` is not finite."""
    bad = any(not math.isfinite(float(v)) for v in values)
    return int(status) | int(Status.NONFINITE) if bad else int(status)


def contact(press, dtheta) -> dict:
    """The joint's position at contact and the command θ_T = θ0 + direction × Δθ_T."""
    if press is None or press.theta0 is None:
        return {"theta0": None, "theta0_std": None, "theta_T": None}
    theta0 = float(press.theta0)
    d = None if dtheta is None else theta0 + float(press.direction) * dtheta
    std = None if press.theta0_std is None else float(press.theta0_std)
    return {"theta0": theta0, "theta0_std": std, "theta_T": d}


def record(e, umbral: float, target: float, press=None) -> dict:
    """One object's :class:`~stiffjax.Estimate` -> the JSON record of ``stiffjax estimate``.

    A non-finite value is written as null, with the ``non-finite`` flag in ``status``.
    """
    status = checked_status(e.status, e.dtheta, e.dp, e.umbral_abs)
    dtheta = finite(e.dtheta)
    return {
        "dtheta": dtheta,
        "dp": finite(e.dp),
        "column": int(e.column),
        "novel": bool(e.novel),
        "umbral_percent": umbral,
        "umbral_abs": finite(e.umbral_abs),
        "target_dF": target,
        "status": describe_status(status),
        **contact(press, dtheta),
        "dtheta_std": None,
        "_status": status,
    }


def public(res: dict) -> dict:
    return {k: v for k, v in res.items() if not k.startswith("_")}


def one_object(res: dict, as_json: bool) -> str:
    """The result of a samples file without an ``object`` column: a text line (or JSON)."""
    if as_json:
        return json.dumps(public(res), allow_nan=False) + "\n"

    def g(v, fmt):
        return "nan" if v is None else format(v, fmt)

    lines = [
        f"dtheta_T = {g(res['dtheta'], '.6g')}  (target dF {res['target_dF']:.4g}, nearest column "
        f"{res['column']}, DP {g(res['dp'], '.4g')} vs U_abs {g(res['umbral_abs'], '.4g')})"
    ]
    if res["novel"]:
        lines.append("novel object: DP > U; press it through the whole range and add it to the map")
    if res["status"] != "ok":
        lines.append(f"note: {res['status']}")
    return "".join(line + "\n" for line in lines)


def cell(v):
    """A CSV cell: "" for None, true/false, repr of a float."""
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    return repr(v) if isinstance(v, float) else v


def objects(labels, results, as_json: bool) -> str:
    """One result per object, in input order: CSV ``object,dtheta,...`` or a JSON list.

    ``results``: records of :func:`record`, or ``{"refused": reason}`` for a
    press skipped for its readings (its other cells empty).
    """
    if as_json:
        out = [{"object": k, **public(res)} for k, res in zip(labels, results)]
        return json.dumps(out, allow_nan=False) + "\n"
    rows = []
    for label, res in zip(labels, results):
        status = res.get("_status")
        rows.append(
            [label]
            + [cell(res.get(c)) for c in ("dtheta", "dp", "column", "novel")]
            + [cell(status), "" if status is None else flags(status)]
            + [cell(res.get(c)) for c in CONTACT_COLUMNS]
            + [res.get("refused", "")]
        )
    return csv_text(OBJECT_COLUMNS, rows)


def stream(rows: list[dict], as_json: bool) -> str:
    """``stiffjax stream``'s per-object rows (one per object and U), CSV or JSON."""
    if as_json:
        return json.dumps(rows, allow_nan=False) + "\n"
    return csv_text(STREAM_COLUMNS, [[cell(r[c]) for c in STREAM_COLUMNS] for r in rows])


def fig6_csv(rows: list[dict]) -> str:
    return csv_text(FIG6_COLUMNS, [[r[c] for c in FIG6_COLUMNS] for r in rows])


def fig6_summary(rows: list[dict]) -> str:
    """One line per U: novel, learned, map size, median error."""
    out = []
    for r in rows:
        line = (
            f"U {r['umbral_percent']:g} %: {r['novel']} of {r['objects']} objects novel, "
            f"{r['learned']} learned, map {r['map_size']} columns"
        )
        if r["dropped"]:
            line += f" ({r['dropped']} not added: map full)"
        if r["measured"]:
            line += (
                f", median error {r['error_percent_median']:.3g} % over {r['measured']} measured"
            )
        out.append(line + "\n")
    return "".join(out)


def fig6_png(rows: list[dict], path: str, title: str, learned_size: int) -> bool:
    """The small Fig. 6 (a: error vs U, b: map size vs U) as a PNG; False without matplotlib."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        warn(f"{path}: not drawn: the PNG needs matplotlib (pip install 'stiffjax[sweeps]').")
        return False
    import io

    u = [r["umbral_percent"] for r in rows]
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.8))
    a.plot(u, [r["error_percent_median"] for r in rows], "o-", label="median")
    a.plot(u, [r["error_percent_p95"] for r in rows], "s--", ms=4, label="95th percentile")
    a.set_xlabel("umbral U (%)")
    a.set_ylabel("|Δθ_T - measured| (%)")
    a.set_title(f"(a) error vs U ({rows[0]['measured']} objects measured at F_T)")
    a.legend(fontsize=8)
    a.grid(alpha=0.3)
    b.plot(u, [r["map_size"] for r in rows], "o-", color="C1", label="columns after the stream")
    b.axhline(learned_size, color="k", ls=":", label=f"map before ({learned_size})")
    b.set_xlabel("umbral U (%)")
    b.set_ylabel("map size (learned curves)")
    b.set_title("(b) map size vs U")
    b.legend(fontsize=8)
    b.grid(alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    write(path, buf.getvalue(), "--fig6")
    return True


def write(path: str, data: bytes, flag: str) -> None:
    """``data`` to ``path`` atomically; ``flag`` names the option the path came from."""
    try:
        atomic_write_bytes(path, data)
    except OSError as e:
        raise CliError(f"{flag} {path}: cannot write ({e.strerror or e}).") from None


def emit(out, text: str) -> None:
    """A result to stdout, or atomically to ``--out``."""
    if out is None:
        sys.stdout.write(text)
    else:
        write(out, text.encode("utf-8"), "--out")
