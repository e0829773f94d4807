"""Settled searches: the displacement whose *settled* force is a target, on any engine.

A physics object has no law to invert: its contact point and its ground truth
are found by settled reaches alone.  :func:`settled_truth` is a safeguarded
secant search per object on ``Δθ -> reach(Δθ)`` (any engine's settled reach:
MJX through :mod:`sims.acquire`, MuJoCo C through :mod:`sims.cpress`);
:func:`search_contacts` runs it for the contact force F_0 from the start pose.
:func:`object_keys` names each object by its parameters (for caches).
"""

from __future__ import annotations

import jax
import numpy as np

from .platforms import Platform

CONTACT_RTOL = 5e-3  # contact point: settled force within 0.5 % of F_0
CONTACT_XTOL = 1e-5  # contact point: or bracketed within this share of the stroke
CONTACT_REACHES = 24  # contact point: most settled reaches per object (pins engage in kinks)
TRUTH_RTOL = 1e-3  # physics truth: settled force within 0.1 % of ΔF_T
TRUTH_REACHES = 8  # physics truth: most settled reaches per object


def object_keys(objs) -> list[bytes]:
    """One key per object of a batch: its parameters' bytes (equal objects, equal keys)."""
    n = int(np.shape(objs.family)[0])
    return [b"".join(np.asarray(f)[i].tobytes() for f in objs) for i in range(n)]


def contact_search(plat: Platform, n: int) -> dict:
    """The contact search's arguments of :func:`settled_truth` for ``n`` objects: the absolute
    settled force F_0 from the start pose (a reach's ΔF plus F_0), from a first reach at a
    thousandth of the stroke, to :data:`CONTACT_RTOL` or a bracket of :data:`CONTACT_XTOL`."""
    return dict(
        target=np.full(n, float(plat.contact_force)),
        guess=np.full(n, 1e-3 * plat.stroke),
        ok=np.ones(n, bool),
        reaches=CONTACT_REACHES,
        rtol=CONTACT_RTOL,
        bisect_every=2,
        xtol=CONTACT_XTOL * plat.stroke,
    )


def search_contacts(plat: Platform, objs, reach_fn):
    """The contact search of :func:`sims.acquire.contact_points` on any engine:
    ``reach_fn(objs, x)`` gives the settled ΔF at ``x`` past the start pose and the
    statuses; returns ``[n]`` contact points (NaN where the search did not converge)."""
    n = int(np.shape(objs.family)[0])
    fc = float(plat.contact_force)

    def absolute(o, x):  # settled force at x past the start pose
        f, st = reach_fn(o, x)
        return f + fc, st

    x, ok = settled_truth(plat, objs, reach_fn=absolute, **contact_search(plat, n))
    return np.where(ok, x, np.nan)


def settled_truth(
    plat: Platform,
    objs,
    target,
    guess,
    ok,
    reaches: int = TRUTH_REACHES,
    *,
    reach_fn,
    rtol: float = TRUTH_RTOL,
    return_residual: bool = False,
    bisect_every: int = 0,
    xtol: float = 0.0,
):
    """The Δθ whose *settled* force is ΔF_T, by settled reaches alone (no formula).

    A safeguarded secant search per object on ``Δθ -> reach(Δθ)``: it starts
    from the contact point (ΔF = 0 at Δθ = 0, by the definition of contact)
    and ``guess`` (the press's crossing), keeps the bracket of the reaches
    below and above ΔF_T, and bisects when a secant step leaves it.  Each
    round reaches only the objects not yet within ``rtol``.

    Args:
      plat, objs: platform and ``[n]`` objects.
      target: ``[n]`` ΔF_T [N].
      guess: ``[n]`` first Δθ (NaN or non-positive: the search starts from
        the stroke's tenth).
      ok: ``[n]`` bool, objects to search (others stay NaN).
      reaches: at most this many reaches per object.
      reach_fn: ``reach_fn(objs, dtheta) -> (ΔF, status)``, the settled
        reach to search with (MJX: :mod:`sims.acquire`'s; MuJoCo C:
        :func:`sims.cpress.c_reach`).
      rtol: relative tolerance on the settled force.
      return_residual: also return the ``[n]`` relative residual
        ``(F - ΔF_T) / ΔF_T`` of the last reach.
      bisect_every: once bracketed, bisect on every k-th round instead of a
        secant step (0: never; a curve with kinks, pins engaging one by one
        near contact, stalls a secant).
      xtol: also converged once the bracket is this narrow [API units]: the
        answer is the bracket's linear interpolation (a force that jumps
        across ΔF_T, a pin engaging, has no reach within ``rtol``).

    Returns:
      ``(dtheta [n] float64, converged [n] bool)`` (NaN where not converged),
      and the residuals if asked.
    """
    target = np.asarray(target, np.float64)
    n = target.shape[0]
    ok = np.asarray(ok, bool).copy()
    x = np.where(np.isfinite(guess) & (np.asarray(guess) > 0), guess, 0.1 * plat.stroke)
    x = np.minimum(np.asarray(x, np.float64), plat.stroke)
    lo_x, lo_f = np.zeros(n), np.zeros(n)  # contact: ΔF = 0 at Δθ = 0
    hi_x, hi_f = np.full(n, np.inf), np.full(n, np.nan)
    prev_x, prev_f = np.zeros(n), np.zeros(n)
    resid = np.full(n, np.nan)
    done = ~ok
    converged = np.zeros(n, bool)
    answer = np.full(n, np.nan)
    for round_ in range(int(reaches)):
        idx = np.flatnonzero(~done)
        if idx.size == 0:
            break
        sub = jax.tree_util.tree_map(lambda a: np.asarray(a)[idx], objs)
        f, st = reach_fn(sub, x[idx])
        bad = st != 0
        ok[idx[bad]] = False
        done[idx[bad]] = True
        idx, f = idx[~bad], f[~bad]
        t = target[idx]
        resid[idx] = (f - t) / t
        good = np.abs(f - t) <= rtol * t
        converged[idx[good]] = True
        done[idx[good]] = True
        xi = x[idx]
        answer[idx[good]] = xi[good]
        below = f < t
        new_lo = below & (xi >= lo_x[idx])
        lo_x[idx], lo_f[idx] = np.where(new_lo, xi, lo_x[idx]), np.where(new_lo, f, lo_f[idx])
        new_hi = ~below & (xi <= hi_x[idx])
        hi_x[idx], hi_f[idx] = np.where(new_hi, xi, hi_x[idx]), np.where(new_hi, f, hi_f[idx])
        narrow = ~good & (hi_x[idx] - lo_x[idx] <= xtol)
        if np.any(narrow):
            j = idx[narrow]
            w = (target[j] - lo_f[j]) / np.maximum(hi_f[j] - lo_f[j], 1e-300)
            answer[j] = lo_x[j] + np.clip(w, 0.0, 1.0) * (hi_x[j] - lo_x[j])
            converged[j] = True
            done[j] = True
        # secant through this reach and the previous one (the contact point first)
        px, pf = prev_x[idx], prev_f[idx]
        den = np.where(np.abs(f - pf) > 1e-12, f - pf, np.nan)
        nxt = xi + (t - f) * (xi - px) / den
        lo, hi = lo_x[idx], hi_x[idx]
        inside = np.isfinite(nxt) & (nxt > lo) & (nxt < hi)
        if bisect_every and round_ % bisect_every == bisect_every - 1:
            inside &= ~np.isfinite(hi)
        mid = np.where(np.isfinite(hi), 0.5 * (lo + hi), np.minimum(2.0 * xi, plat.stroke))
        nxt = np.where(inside, nxt, mid)
        prev_x[idx], prev_f[idx] = xi, f
        # a target past the stroke cannot be held: that object is unreachable
        over = nxt > plat.stroke
        ok[idx[over]] = False
        done[idx[over]] = True
        x[idx] = np.minimum(nxt, plat.stroke)
    ok &= converged
    # a converged object's answer: its last reach (x moved on after it), or the
    # interpolation of a bracket narrower than xtol
    out = np.where(ok, answer, np.nan)
    return (out, ok, resid) if return_residual else (out, ok)
