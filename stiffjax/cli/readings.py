"""Readings -> presses and samples: the checks and the noise handling every input shares.

A CSV row and a bag's force message become the same :class:`Reading` (where
it came from, ΔF, Δθ), so a press read from a bag is checked, cleaned and
refused exactly as the same press written in a CSV file:

* ΔF is an increment from first contact, >= 0; with ``noise`` > 0 (the
  ``--noise`` sensor std) a ΔF down to -4 noise counts as 0;
* a press is a loading curve: Δθ strictly increasing, ΔF not decreasing;
  with ``noise`` > 0 ΔF becomes its running maximum (a dip of up to 4 noise
  is noise, a deeper one an unloading: refused) and a repeated Δθ is merged
  into the reading before it;
* a press must rise by more than 4 noise (a running maximum of pure noise
  creeps up too).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .errors import CliError
from .tables import cell_float, where


class Reading(NamedTuple):
    """One reading: ``at`` says where it came from (``"row 12"``, ``"t=1.000000000 s"``)."""

    at: str
    dF: float
    dtheta: float


class Press(NamedTuple):
    """One object's press, checked and cleaned: ``dF``, ``dtheta`` arrays, ``at`` per reading."""

    label: str
    at: list
    dF: np.ndarray
    dtheta: np.ndarray


class Samples(NamedTuple):
    """One object's initial samples and its target grasp force (None: the ``--force`` flag's)."""

    label: str | None
    at: list
    dF: np.ndarray
    dtheta: np.ndarray
    force: float | None


def increment(prefix: str, name: str, v: float, floor: float = 0.0) -> float:
    """A ΔF or Δθ from first contact: ``>= -floor`` (the noise allowance), clipped to >= 0.

    ``name`` is how the error calls the value (``"column dF"``, ``"dtheta"``).
    """
    if v >= -floor:
        return max(v, 0.0)
    if not name.endswith("dF"):
        hint = "; measure it from the first contact"
    elif floor:
        hint = f", more than 4 sigma = {floor:g} below 0: check F_0 or SIGMA"
    else:
        hint = (
            "; a noisy sensor's readings just past contact may fall below F_0: pass --noise SIGMA"
        )
    raise CliError(
        f"{prefix}{name} is {v}; increments are measured from first contact and must be >= 0{hint}."
    )


def csv_readings(path: str, rows: list[dict], noise: float, label=None) -> list[Reading]:
    """CSV rows with ``dF``, ``dtheta`` cells -> readings; errors name the row (and ``label``)."""
    tol = 4.0 * noise
    out = []
    for r in rows:
        at = where(path, r, label)
        dF = increment(at, "column dF", cell_float(path, r, "dF", label), tol)
        dt = increment(at, "column dtheta", cell_float(path, r, "dtheta", label))
        out.append(Reading(f"row {r['_row']}", dF, dt))
    return out


def grasp_force(path: str, row: dict, label, contact_force: float) -> float:
    """The ``force`` cell of a row: a finite F_T [N] above the contact force F_0."""
    text = row["force"]
    prefix = f"{path}: row {row['_row']}: object {label!r}: column force"
    try:
        v = float(text)
    except ValueError:
        raise CliError(f"{prefix} is {text!r}, not a number.") from None
    if not (np.isfinite(v) and v > 0):
        raise CliError(
            f"{prefix} is {text!r}; give the desired grasp force F_T, a positive, finite force [N]."
        )
    if v <= contact_force:
        raise CliError(
            f"{prefix} {v:g} must be above --contact-force {contact_force:g}: the target is the "
            "increment F_T - F_0 from first contact."
        )
    return v


def press(path: str, label: str, readings: list[Reading], noise: float) -> Press:
    """One object's readings -> its checked loading curve (see the module doc)."""
    tol = 4.0 * noise
    pts = list(readings)
    if len(pts) < 2:
        raise CliError(
            f"{path}: {pts[0].at}: object {label!r} has a single reading; a press needs >= 2."
        )
    if noise > 0:
        pts = loading_curve(path, label, pts, tol)
    for p0, p1 in zip(pts, pts[1:]):
        if p1.dtheta <= p0.dtheta:
            fix = (
                "keep readings in press order"
                if noise > 0
                else "keep readings in press order and drop repeats (--noise SIGMA merges repeats)"
            )
            raise CliError(
                f"{path}: {p1.at}: object {label!r}: dtheta {p1.dtheta} does not increase from "
                f"{p0.dtheta} ({p0.at}); {fix}."
            )
        if p1.dF < p0.dF:
            raise CliError(
                f"{path}: {p1.at}: object {label!r}: dF falls from {p0.dF} to {p1.dF} while "
                "pressing in; a learning curve must be a loading press (drop unloading readings, "
                "or pass --noise SIGMA for a noisy sensor)."
            )
    if len(pts) < 2:
        raise CliError(
            f"{path}: {pts[0].at}: object {label!r} has a single distinct dtheta reading; "
            "a press needs >= 2."
        )
    dF = np.array([p.dF for p in pts])
    # with noise, a rise within 4 sigma may be noise alone (its running maximum always creeps up)
    if dF[-1] - dF[0] <= tol:
        within = f", within 4 sigma = {tol:g}" if tol else ""
        raise CliError(
            f"{path}: {pts[-1].at}: object {label!r} shows no force increase "
            f"({dF[-1] - dF[0]:.4g}{within}); the press made no contact or stopped too early."
        )
    return Press(label, [p.at for p in pts], dF, np.array([p.dtheta for p in pts]))


def loading_curve(path: str, label: str, pts: list[Reading], tol: float) -> list[Reading]:
    """Noisy readings (ΔF >= 0) of one press -> its loading curve.

    ΔF becomes its running maximum (a dip of up to ``tol`` is noise, a deeper
    one an unloading: an error) and a repeated Δθ is merged into the reading
    before it (keeping the larger ΔF).
    """
    out = [pts[0]]
    top = pts[0].dF
    for p in pts[1:]:
        if p.dF < top - tol:
            raise CliError(
                f"{path}: {p.at}: object {label!r}: dF {p.dF} is {top - p.dF:.4g} below the "
                f"press's running maximum {top}, more than 4 sigma = {tol:g}: the press backed off "
                "(drop unloading readings)."
            )
        top = max(top, p.dF)
        if p.dtheta == out[-1].dtheta:
            out[-1] = out[-1]._replace(dF=top)
        else:
            out.append(p._replace(dF=top))
    return out


def samples(path: str, label, readings: list[Reading], force=None) -> Samples:
    """One object's samples (>= 2); ``label`` None: the file holds one object."""
    if len(readings) < 2:
        if label is None:
            raise CliError(
                f"{path}: {readings[0].at}: one sample; the estimator needs >= 2 (the paper uses "
                "3)."
            )
        raise CliError(
            f"{path}: {readings[0].at}: object {label!r} has a single sample; the estimator needs "
            ">= 2 (the paper uses 3)."
        )
    return Samples(
        label,
        [r.at for r in readings],
        np.array([r.dF for r in readings]),
        np.array([r.dtheta for r in readings]),
        force,
    )


def same_force(path: str, label, rows: list[dict], forces: list[float]) -> float:
    """An object's one target force: the same on all its rows."""
    for r, f in zip(rows[1:], forces[1:]):
        if f != forces[0]:
            raise CliError(
                f"{path}: row {r['_row']}: object {label!r}: force {f:g} differs from "
                f"{forces[0]:g} (row {rows[0]['_row']}); an object has one target force: give it "
                "on all its rows."
            )
    return forces[0]


def press_grid(presses, points: int):
    """Presses of any lengths -> ``(dF, dtheta)`` ``[presses, points]``, uniform in Δθ.

    The library takes presses as equal-length arrays; every command that
    hands it presses (learn, add, stream) resamples them this one way.
    """
    dF = np.empty((len(presses), points))
    dt = np.empty((len(presses), points))
    for k, p in enumerate(presses):
        grid = np.linspace(p.dtheta[0], p.dtheta[-1], points)
        dt[k] = grid
        dF[k] = np.interp(grid, p.dtheta, p.dF)
    return dF, dt


def at_levels(p: Press, levels) -> Samples:
    """Samples of a press at force levels: its first reading at or above each level.

    This is force-control sampling (:func:`stiffjax.force_levels`) read off a
    recorded press: the controller stops once the reading reaches a level.
    Levels the press never reached give no sample.
    """
    idx = np.unique(np.searchsorted(p.dF, np.asarray(levels, float), side="left"))
    idx = idx[idx < len(p.dF)]  # (two levels met at one reading give one sample)
    return Samples(p.label, [p.at[i] for i in idx], p.dF[idx], p.dtheta[idx], None)


# a press covers a map's range if its top reaches it to this relative precision (a map is
# float32: a press of float32 readings may stop one rounding below the top it set)
COVER_RTOL = 1e-5


def covers(p: Press, top: float) -> bool:
    """Whether the press reaches a map's top force ``row_dF[-1]`` (to ``COVER_RTOL``)."""
    return float(p.dF[-1]) >= top * (1.0 - COVER_RTOL)


def dtheta_at(p: Press, target_dF: float):
    """The press's own Δθ at ``target_dF`` (linear between readings), None past its top."""
    if target_dF > p.dF[-1]:
        return None
    return float(np.interp(target_dF, p.dF, p.dtheta))
