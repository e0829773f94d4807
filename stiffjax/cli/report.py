"""What the commands print or write: result records, tables, the small Fig. 6, and where
they go (stdout, or a file written atomically)."""

from __future__ import annotations

import json
import sys

from ..io import atomic_write_bytes
from ..status import STATUS_TEXT, describe_status
from .errors import CliError, warn
from .tables import csv_text

OBJECT_COLUMNS = ["object", "dtheta", "dp", "column", "novel", "status", "flags"]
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
    "map_size",
    "status",
    "flags",
    "measured_dtheta",
    "error_percent",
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


def record(e, umbral: float, target: float) -> dict:
    """One object's :class:`~stiffjax.Estimate` -> the JSON record of ``stiffjax estimate``."""
    return {
        "dtheta": float(e.dtheta),
        "dp": float(e.dp),
        "column": int(e.column),
        "novel": bool(e.novel),
        "umbral_percent": umbral,
        "umbral_abs": float(e.umbral_abs),
        "target_dF": target,
        "status": describe_status(int(e.status)),
    }


def one_object(res: dict, as_json: bool) -> str:
    """The result of a samples file without an ``object`` column: a text line (or JSON)."""
    if as_json:
        return json.dumps(res) + "\n"
    lines = [
        f"dtheta_T = {res['dtheta']:.6g}  (target dF {res['target_dF']:.4g}, nearest column "
        f"{res['column']}, DP {res['dp']:.4g} vs U_abs {res['umbral_abs']:.4g})"
    ]
    if res["novel"]:
        lines.append("novel object: DP > U; press it through the whole range and add it to the map")
    if res["status"] != "ok":
        lines.append(f"note: {res['status']}")
    return "".join(line + "\n" for line in lines)


def objects(labels, results, as_json: bool) -> str:
    """One result per object, in input order: CSV ``object,dtheta,...`` or a JSON list.

    ``results``: ``[(record, status bitfield)]``.
    """
    if as_json:
        return json.dumps([{"object": k, **res} for k, (res, _) in zip(labels, results)]) + "\n"
    rows = [
        [
            label,
            repr(res["dtheta"]),
            repr(res["dp"]),
            res["column"],
            "true" if res["novel"] else "false",
            status,
            flags(status),
        ]
        for label, (res, status) in zip(labels, results)
    ]
    return csv_text(OBJECT_COLUMNS, rows)


def stream(rows: list[dict], as_json: bool) -> str:
    """``stiffjax stream``'s per-object rows (one per object and U), CSV or JSON."""
    if as_json:
        return json.dumps(rows) + "\n"

    def cell(v):
        if v is None:
            return ""
        if isinstance(v, bool):
            return "true" if v else "false"
        return repr(v) if isinstance(v, float) else v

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
