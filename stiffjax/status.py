"""Status bits: one vocabulary for every stiffjax and sims result.

Under ``jit``/``vmap`` a function cannot raise, so each result carries an
int32 ``status`` bitfield: 0 is "ok", every set bit names one thing a guard
changed or could not do.  The bits are the members of :class:`Status`, an
:class:`enum.IntFlag` (as MJX's ``DisableBit``), so ``status & Status.X``
tests a bit on a NumPy or JAX array and :func:`describe_status` turns a
bitfield into words.  The estimator, the closed loops and the simulated
platforms (:mod:`sims`) all use these values.
"""

from __future__ import annotations

import enum


class Status(enum.IntFlag):
    """One bit per condition; a result's ``status`` is their OR (0 = ok)."""

    OK = 0
    # estimator (stiffjax.estimate and the batched/streamed/real-time forms)
    TARGET_EXTRAPOLATED = 1  # target ΔF outside the learned row range
    SAMPLE_EXTRAPOLATED = 2  # a sample ΔF outside the learned row range
    NONFINITE = 4  # non-finite or negative input, or a non-finite simulation state: NaN result
    CAPACITY_FULL = 8  # novel object not added: map at capacity
    # motor command generator and joint (closed loops)
    UNREACHABLE = 16  # the joint command needs tensions outside [0, 1]: clipped
    K_RANGE = 32  # co-contraction K outside (0, 1): clipped
    VAM_UNSTABLE = 64  # learning rate past the Eq. 7 stability bound: step clamped
    NOT_SETTLED = 128  # the joint or a settled reach had not settled by the end of the run
    DEGENERATE = 256  # a baseline fit had too little information (equal/zero samples)
    # displacement generator (Eqs. 5-6)
    EQ6_CLIPPED = 512  # generator="paper": Eq. 6 radicand < 0, the column's Z_T used instead
    SAMPLES_UNORDERED = 1024  # a sample's ΔF or Δθ fell along the press: running maxima used
    EXPONENT_CLIPPED = 2048  # the shape exponent beyond the last sample was capped
    # simulated presses (sims)
    NO_CONTACT = 4096  # the reading never reached the contact force within the stroke
    STROKE = 8192  # the press reached the end of the stroke before finishing
    FORCE_LIMIT = 16384  # the press reached the force limit before finishing
    UNFINISHED = 32768  # press: step budget spent before every level was crossed


STATUS_TEXT = {
    Status.TARGET_EXTRAPOLATED: "target outside learned range",
    Status.SAMPLE_EXTRAPOLATED: "sample outside learned range",
    Status.NONFINITE: "non-finite or negative input, or a non-finite simulation state",
    Status.CAPACITY_FULL: "map full, novel object not added",
    Status.UNREACHABLE: "tensions clipped: target not reachable",
    Status.K_RANGE: "co-contraction K outside (0, 1)",
    Status.VAM_UNSTABLE: "VAM learning rate clamped to its stability bound",
    Status.NOT_SETTLED: "not settled",
    Status.DEGENERATE: "degenerate samples for the fit",
    Status.EQ6_CLIPPED: "Eq. 6 had no real root: nearest curve used",
    Status.SAMPLES_UNORDERED: "samples not increasing: running maxima used",
    Status.EXPONENT_CLIPPED: "shape exponent beyond the samples capped",
    Status.NO_CONTACT: "no contact",
    Status.STROKE: "end of stroke",
    Status.FORCE_LIMIT: "force limit",
    Status.UNFINISHED: "step budget spent",
}


def describe_status(status) -> str:
    """Human-readable text for a status bitfield (``"ok"`` when zero)."""
    status = int(status)
    parts = [text for bit, text in STATUS_TEXT.items() if status & bit]
    unknown = status & ~sum(Status)
    if unknown:
        parts.append(f"unknown bits {unknown:#x}")
    return ", ".join(parts) if parts else "ok"
