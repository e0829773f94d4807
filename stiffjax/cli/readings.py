"""Readings -> presses and samples: the checks and the noise handling every input shares.

A CSV row and a bag's force message become the same :class:`Reading` (where
it came from, ΔF, Δθ), so a press read from a bag is checked, cleaned and
refused exactly as the same press written in a CSV file:

* ΔF is an increment from first contact, >= 0; with ``noise`` > 0 (the
  ``--noise`` sensor std σ) a ΔF down to ``NEGATIVE_SIGMA`` σ below 0 counts
  as 0;
* a press is a loading curve: Δθ strictly increasing, ΔF not decreasing.
  With ``noise`` > 0 a repeated Δθ is merged (its readings averaged) and the
  press becomes its monotone fit, the isotonic (pool-adjacent-violators)
  regression of its ΔF on Δθ: the least-squares non-decreasing curve, which
  noise cannot push above the signal the way a running maximum does; each
  block of readings it pools is one point (mean ΔF at mean Δθ).
  A back-off is a sustained fall: the mean of ``BACKOFF_READINGS``
  consecutive readings more than ``BACKOFF_SIGMA`` σ below the highest such
  mean before it (10 ms at 500 Hz); no single reading is one;
* a press must rise by more than 4 noise.

A press refused for its readings raises :class:`PressRefused`: the commands
skip that press with a warning and a row in their output, or stop
(``--strict``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .errors import CliError

# a ΔF reading this many σ below 0 is refused (one honest reading in ~1e9 falls that low)
NEGATIVE_SIGMA = 6.0
# a back-off: the mean of this many consecutive readings ...
BACKOFF_READINGS = 5
# ... this many σ below the highest such mean before it
BACKOFF_SIGMA = 4.0


class PressRefused(CliError):
    """One press's readings are not a loading press: ``at`` is where, ``label`` whose."""

    def __init__(self, message: str, label=None, at=None):
        super().__init__(message)
        self.label, self.at = label, at


class Reading(NamedTuple):
    """One reading: ``at`` says where it came from (``"row 12"``, ``"t=1.000000000 s"``)."""

    at: str
    dF: float
    dtheta: float


class Raw(NamedTuple):
    """One reading as read, before its checks: ``where`` prefixes its errors
    (``"PATH: row 12: "``), ``at`` names it, ``dF`` and ``dtheta`` as read."""

    where: str
    at: str
    dF: float
    dtheta: float


class Contact(NamedTuple):
    """One object's raw readings and where contact was: a bag's contact
    (:func:`stiffjax.cli.bags.cut_contacts`) or a CSV file's rows of one object (no
    contact point: ``theta0`` None, its readings increments from it)."""

    label: str
    readings: list  # [Raw], ΔF from F0 (not yet checked), Δθ from the contact point
    theta0: float | None  # the joint's position at contact (where the force is F0)
    theta0_std: float | None  # its standard error (0 for the noise-free crossing)
    direction: float  # +1 / -1: the way the joint pressed


class Press(NamedTuple):
    """One object's press, checked and cleaned: ``dF``, ``dtheta`` arrays, ``at`` per reading.

    A bag's press knows where contact was: ``theta0`` the joint's position
    there (its standard error ``theta0_std``) and ``direction`` (+1/-1) the
    way the joint pressed, so a displacement Δθ is the joint command
    ``theta0 + direction * Δθ``; a CSV press (increments only) has None.
    """

    label: str
    at: list
    dF: np.ndarray
    dtheta: np.ndarray
    theta0: float | None = None
    theta0_std: float | None = None
    direction: float = 1.0


class Samples(NamedTuple):
    """One object's initial samples and its target grasp force (None: the ``--force`` flag's);
    ``press`` the bag press they were read off (its contact point), None for a CSV file."""

    label: str | None
    at: list
    dF: np.ndarray
    dtheta: np.ndarray
    force: float | None
    press: Press | None = None


def increment(prefix: str, name: str, v: float, floor: float = 0.0) -> float:
    """A ΔF or Δθ from first contact: ``>= -floor`` (the noise allowance), clipped to >= 0.

    ``name`` is how the error calls the value (``"column dF"``, ``"dtheta"``).
    """
    if v >= -floor:
        return max(v, 0.0)
    if not name.endswith("dF"):
        hint = "; measure it from the first contact"
    elif floor:
        hint = f", more than {NEGATIVE_SIGMA:g} sigma = {floor:g} below 0: check F_0 or SIGMA"
    else:
        hint = (
            "; a noisy sensor's readings just past contact may fall below F_0: pass --noise SIGMA"
        )
    raise PressRefused(
        f"{prefix}{name} is {v}; increments are measured from first contact and must be >= 0{hint}."
    )


def increments(raw: list[Raw], floor: float, column: bool = False) -> list[Reading]:
    """Raw readings -> readings of increments from first contact (:func:`increment`), ΔF
    down to ``floor`` below 0 counted as 0; ``column``: errors name CSV columns."""
    dF_name, dt_name = ("column dF", "column dtheta") if column else ("dF", "dtheta")
    return [
        Reading(
            r.at, increment(r.where, dF_name, r.dF, floor), increment(r.where, dt_name, r.dtheta)
        )
        for r in raw
    ]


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
    """One object's readings -> its checked loading curve (see the module doc).

    Raises:
      PressRefused: the readings are not one loading press (the error names the reading).
    """
    tol = 4.0 * noise
    pts = list(readings)
    if len(pts) < 2:
        raise PressRefused(
            f"{path}: {pts[0].at}: object {label!r} has a single reading; a press needs >= 2.",
            label,
            pts[0].at,
        )
    if noise > 0:
        pts = loading_curve(path, label, pts, noise)
    for p0, p1 in zip(pts, pts[1:]):
        if p1.dtheta <= p0.dtheta:
            fix = (
                "keep readings in press order"
                if noise > 0
                else "keep readings in press order and drop repeats (--noise SIGMA merges repeats)"
            )
            raise PressRefused(
                f"{path}: {p1.at}: object {label!r}: dtheta {p1.dtheta} does not increase from "
                f"{p0.dtheta} ({p0.at}); {fix}.",
                label,
                p1.at,
            )
        if p1.dF < p0.dF:
            raise PressRefused(
                f"{path}: {p1.at}: object {label!r}: dF falls from {p0.dF} to {p1.dF} while "
                "pressing in; a learning curve must be a loading press (drop unloading readings, "
                "or pass --noise SIGMA for a noisy sensor).",
                label,
                p1.at,
            )
    if len(pts) < 2:
        raise PressRefused(
            f"{path}: {pts[0].at}: object {label!r} has a single distinct dtheta reading; "
            "a press needs >= 2.",
            label,
            pts[0].at,
        )
    dF = np.array([p.dF for p in pts])
    # with noise, a rise within 4 sigma may be noise alone
    if dF[-1] - dF[0] <= tol:
        within = f", within 4 sigma = {tol:g}" if tol else ""
        raise PressRefused(
            f"{path}: {pts[-1].at}: object {label!r} shows no force increase "
            f"({dF[-1] - dF[0]:.4g}{within}); the press made no contact or stopped too early.",
            label,
            pts[-1].at,
        )
    return Press(label, [p.at for p in pts], dF, np.array([p.dtheta for p in pts]))


def isotonic(y, w=None) -> np.ndarray:
    """The non-decreasing least-squares fit of ``y`` (weights ``w``): pool adjacent violators.

    A dozen lines of NumPy (no new dependency); ``scipy.optimize.isotonic_regression``
    gives the same values (tested).
    """
    y = np.asarray(y, float)
    w = np.ones_like(y) if w is None else np.asarray(w, float)
    mean, weight, count = [], [], []
    for v, wt in zip(y, w):
        mean.append(v)
        weight.append(wt)
        count.append(1)
        while len(mean) > 1 and mean[-2] > mean[-1]:
            m1, w1, c1 = mean.pop(), weight.pop(), count.pop()
            wsum = weight[-1] + w1
            mean[-1] = (mean[-1] * weight[-1] + m1 * w1) / wsum
            weight[-1] = wsum
            count[-1] += c1
    return np.repeat(mean, count)


def backoff(dF: np.ndarray, noise: float):
    """The first reading of a sustained fall (see the module doc), or None.

    The mean of each ``BACKOFF_READINGS`` consecutive readings is compared with
    the highest such mean before it (means of whole windows that end before it starts).
    """
    n = BACKOFF_READINGS
    if len(dF) < 2 * n:
        return None
    c = np.concatenate([[0.0], np.cumsum(dF)])
    m = (c[n:] - c[:-n]) / n  # m[i]: mean of readings i..i+n-1
    best = np.maximum.accumulate(m)
    # windows i and i - n do not overlap: the earlier window's running best against window i
    level = best[:-n] - BACKOFF_SIGMA * noise
    bad = np.flatnonzero(m[n:] < level)
    if len(bad) == 0:
        return None
    j = int(bad[0])  # window j + n has fallen: its first reading below the level
    window = dF[j + n : j + 2 * n]
    return j + n + int(np.argmax(window < level[j]))


def loading_curve(path: str, label: str, pts: list[Reading], noise: float) -> list[Reading]:
    """Noisy readings (ΔF >= 0) of one press -> its loading curve.

    A repeated Δθ is merged into the reading before it (their ΔF averaged);
    the press becomes its isotonic fit (:func:`monotone_points`); a
    sustained fall (:func:`backoff`) refuses the press, naming the reading
    where the fall begins.
    """
    dF = np.array([p.dF for p in pts])
    i = backoff(dF, noise)
    if i is not None:
        raise PressRefused(
            f"{path}: {pts[i].at}: object {label!r}: the force falls more than "
            f"{BACKOFF_SIGMA:g} sigma = {BACKOFF_SIGMA * noise:.4g} below the press's level, "
            f"sustained over {BACKOFF_READINGS} readings: the press backed off (drop unloading "
            "readings).",
            label,
            pts[i].at,
        )
    merged, weight = [pts[0]], [1.0]
    for p in pts[1:]:
        if p.dtheta == merged[-1].dtheta:
            w = weight[-1]
            merged[-1] = merged[-1]._replace(dF=(merged[-1].dF * w + p.dF) / (w + 1.0))
            weight[-1] = w + 1.0
        else:
            merged.append(p)
            weight.append(1.0)
    return monotone_points(merged, np.asarray(weight))


def monotone_points(pts: list[Reading], weight: np.ndarray) -> list[Reading]:
    """The isotonic fit of the readings' ΔF as one point per block it pools: the block's
    mean ΔF (clipped to >= 0) at its readings' mean Δθ, named after its first reading.

    A block's readings share one fitted ΔF; its centroid keeps the curve strictly
    increasing in both ΔF and Δθ, so reading Δθ back at a ΔF between blocks interpolates
    between their centroids instead of jumping across a flat step.
    """
    dF = np.array([p.dF for p in pts])
    dt = np.array([p.dtheta for p in pts])
    fit = isotonic(dF, weight)
    starts = np.flatnonzero(np.concatenate([[True], np.diff(fit) != 0]))
    ends = np.append(starts[1:], len(fit))
    # a block of one reading: its own weighted mean, elementwise; longer blocks one by one
    mean = weight[starts] * dt[starts] / weight[starts]
    for k in np.flatnonzero(ends - starts > 1):
        a, b = starts[k], ends[k]
        mean[k] = np.sum(weight[a:b] * dt[a:b]) / np.sum(weight[a:b])
    top = np.maximum(fit[starts], 0.0)
    return [Reading(pts[a].at, float(f), float(m)) for a, f, m in zip(starts, top, mean)]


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


# a sample read off a noisy press: its points within this many σ of the level (a band as wide
# as the contact point's ramp, bags.RAMP_SIGMA σ) ...
SAMPLE_SIGMA = 10.0
# ... at least this many of them, fitted by a straight line
SAMPLE_POINTS = 3


def at_levels(p: Press, levels, noise: float = 0.0) -> Samples:
    """Samples of a press at force levels, as force-control sampling reads them.

    This is force-control sampling (:func:`stiffjax.force_levels`) read off a
    recorded press: the controller stops once the reading reaches a level.
    Without noise a sample is the press's first reading at or above each
    level.  With noise (``noise`` the sensor's σ) one reading's Δθ carries
    the whole σ through the curve's slope; the sample is where the press's
    straight-line least-squares fit (ΔF on Δθ) over its points within
    ``SAMPLE_SIGMA`` σ of the level reaches the level, named after that first
    reading (the line through the two points around the level where the band
    holds fewer than ``SAMPLE_POINTS``).  Levels the press never reached give
    no sample.
    """
    levels = np.asarray(levels, float)
    first = np.searchsorted(p.dF, levels, side="left")
    if noise <= 0:
        idx = np.unique(first[first < len(p.dF)])  # (two levels met at one reading: one sample)
        return Samples(p.label, [p.at[i] for i in idx], p.dF[idx], p.dtheta[idx], None, p)
    keep = first < len(p.dF)
    # (bands of close levels overlap: their samples stay a loading curve)
    dt = np.maximum.accumulate([level_dtheta(p, v, noise) for v in levels[keep]])
    return Samples(p.label, [p.at[i] for i in first[keep]], levels[keep], dt, None, p)


def level_dtheta(p: Press, level: float, noise: float) -> float:
    """Where a noisy press reaches ``level`` (see :func:`at_levels`)."""
    band = np.abs(p.dF - level) <= SAMPLE_SIGMA * noise
    if np.count_nonzero(band) >= SAMPLE_POINTS:
        slope, icpt = np.polyfit(p.dtheta[band], p.dF[band], 1)
        if slope > 0:
            return float((level - icpt) / slope)
    return float(np.interp(level, p.dF, p.dtheta))


# a press covers a map's range if its top reaches it to this relative precision (a map is
# float32: a press of float32 readings may stop one rounding below the top it set) ...
COVER_RTOL = 1e-5
# ... and a noisy press stopping within this many σ below the top (the top of a press stopped by
# a force controller at a measured force scatters by σ around the training presses', and a
# session object softer than every training object stops sooner) is learned, extended to the
# top by its own fit: the straight line (ΔF on Δθ) through its points within EXTEND_SIGMA σ of
# its own top
EXTEND_SIGMA = 10.0
EXTEND_POINTS = 3


class Learnable(NamedTuple):
    """Whether a press can become a column of a map as it stands (:func:`learnable`).

    ``press``: the press to learn (extended to the map's top where ``extended_dF`` > 0, the
    ΔF it was extended by), None when it cannot be learned: ``why`` says why.
    """

    press: Press | None
    extended_dF: float
    why: str


def learnable(p: Press, top: float, noise: float = 0.0) -> Learnable:
    """The one rule ``add`` and ``stream`` learn a press by, against a map's top force ``top``.

    A press reaching ``top`` (to ``COVER_RTOL``) is learned as it is; a noisy
    press stopping within ``EXTEND_SIGMA`` σ below it is learned extended to
    ``top`` by its own fit (:func:`extend`), and says by how much; any other
    is not learned, and ``why`` says how short it stops.
    """
    short = top - float(p.dF[-1])
    if short <= top * COVER_RTOL:
        return Learnable(p, 0.0, "")
    if noise > 0 and short <= EXTEND_SIGMA * noise:
        return Learnable(extend(p, top, noise), short, "")
    within = f" (more than {EXTEND_SIGMA:g} sigma = {EXTEND_SIGMA * noise:.4g})" if noise else ""
    return Learnable(
        None,
        0.0,
        f"its press stops at dF {p.dF[-1]:.4g}, {short:.4g} short of the map's range "
        f"0..{top:.4g}{within}: press it through the whole range",
    )


def extend(p: Press, top: float, noise: float) -> Press:
    """The press with one point added at ``top``: where the straight-line least-squares fit
    (ΔF on Δθ) over its points within ``EXTEND_SIGMA`` σ of its own top reaches ``top``
    (its last segment's line where that band holds fewer than ``EXTEND_POINTS`` points or
    the fit does not rise)."""
    band = p.dF >= p.dF[-1] - EXTEND_SIGMA * noise
    slope = 0.0
    if np.count_nonzero(band) >= EXTEND_POINTS:
        slope, icpt = np.polyfit(p.dtheta[band], p.dF[band], 1)
        at = (top - icpt) / slope if slope > 0 else -np.inf
    if not slope > 0 or not at > p.dtheta[-1]:
        rise = (p.dF[-1] - p.dF[-2]) / (p.dtheta[-1] - p.dtheta[-2])
        at = p.dtheta[-1] + (top - p.dF[-1]) / rise
    return p._replace(
        at=[*p.at, p.at[-1]],
        dF=np.append(p.dF, top),
        dtheta=np.append(p.dtheta, float(at)),
    )


def dtheta_at(p: Press, target_dF: float):
    """The press's own Δθ at ``target_dF`` (linear between readings), None past its top."""
    if target_dF > p.dF[-1]:
        return None
    return float(np.interp(target_dF, p.dF, p.dtheta))
