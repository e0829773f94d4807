"""Independent NumPy (float64) reference of the estimator, written from the paper.

Loops and plain NumPy on purpose: it shares no code with stiffjax, so
agreement with it checks the JAX implementation, not itself.
"""

import numpy as np


def resample(cdF, cdt, rows):
    xp = np.concatenate([[0.0], np.maximum.accumulate(np.asarray(cdF, float))])
    fp = np.concatenate([[0.0], np.asarray(cdt, float)])
    z = np.interp(rows, xp, fp)
    for i, r in enumerate(rows):
        if r > xp[-1]:
            z[i] = fp[-1] + (fp[-1] - fp[-2]) / (xp[-1] - xp[-2]) * (r - xp[-1])
    return z


def area_mean(v):
    # ∫ v dΔF / span on a uniform grid, trapezoid rule.
    return np.trapezoid(v, dx=1.0) / (len(v) - 1)


class Map:
    def __init__(self, curves_dF, curves_dt, rows=64, capacity=256):
        n = len(curves_dF)
        top = min(c[-1] for c in curves_dF)
        self.rows = np.linspace(0.0, top, rows)
        self.cols = [resample(a, b, self.rows) for a, b in zip(curves_dF, curves_dt)]
        self.capacity = capacity
        order = np.argsort([area_mean(c) for c in self.cols])
        s = [self.cols[k] for k in order]
        self.gap = np.mean(
            [area_mean(np.sqrt(np.abs(s[k + 1] ** 2 - s[k] ** 2))) for k in range(n - 1)]
        )

    def read(self, j, dF):
        r = self.rows
        step = r[1] - r[0]
        i = min(max(int(np.floor(dF / step)), 0), len(r) - 2)
        t = dF / step - i
        return self.cols[j][i] * (1 - t) + self.cols[j][i + 1] * t


def signed_err(dt, z):
    d = dt * dt - z * z
    return np.sign(d) * np.sqrt(abs(d))


def umbral_unit(m, j, norm="training"):
    """What U = 100 % stands for: the training gap, or (``"bracket"``) the mean Eq. 3 area
    between column j and its nearest columns below and above it in mean displacement."""
    if norm == "training":
        return m.gap
    assert norm == "bracket", norm
    means = [area_mean(c) for c in m.cols]
    below = [k for k in range(len(means)) if means[k] < means[j]]
    above = [k for k in range(len(means)) if means[k] > means[j]]
    near = [max(below, key=lambda k: means[k])] if below else []
    near += [min(above, key=lambda k: means[k])] if above else []
    if not near:
        return m.gap
    return np.mean([area_mean(np.sqrt(np.abs(m.cols[j] ** 2 - m.cols[k] ** 2))) for k in near])


def estimate(m, s_dF, s_dt, target, umbral, order=2, norm="training"):
    sse = [
        sum((s_dt[n] - m.read(j, s_dF[n])) ** 2 for n in range(len(s_dF)))
        for j in range(len(m.cols))
    ]
    j = int(np.argmin(sse))
    err = np.array([signed_err(s_dt[n], m.read(j, s_dF[n])) for n in range(len(s_dF))])
    dp = np.max(np.abs(err))
    u_abs = umbral / 100.0 * umbral_unit(m, j, norm)
    novel = dp > u_abs or u_abs <= 0
    b = np.polyfit(s_dF, err, order - 1)  # numpy: degree, highest power first
    err_t = np.polyval(b, target)
    z_t = m.read(j, target)
    rad = np.sign(err_t) * err_t**2 + z_t**2
    dtheta = np.sqrt(rad) if rad > 0 else z_t  # no real root: nearest column
    return dict(dtheta=dtheta, dp=dp, column=j, novel=novel, err=err, u_abs=u_abs)


def run_stream(
    m, s_dF, s_dt, c_dF, c_dt, targets, umbral, order=2, generator="paper", norm="training"
):
    """The objects in order; a novel one's curve is appended as the next column (while there is
    room) and read there.  Also returns each decision's ``dp`` and ``u_abs``."""
    out = dict(dtheta=[], novel=[], added=[], map_size=[], column=[], dp=[], u_abs=[])
    for k in range(len(targets)):
        if generator == "paper":
            e = estimate(m, s_dF[k], s_dt[k], targets[k], umbral, order, norm)
        else:
            e = estimate_monotone(m, s_dF[k], s_dt[k], targets[k], umbral, norm)
        added = e["novel"] and len(m.cols) < m.capacity
        if added:
            m.cols.append(resample(c_dF[k], c_dt[k], m.rows))
            d, col = m.read(len(m.cols) - 1, targets[k]), len(m.cols) - 1
        else:
            d, col = e["dtheta"], e["column"]
        out["dtheta"].append(d)
        out["novel"].append(e["novel"])
        out["added"].append(added)
        out["map_size"].append(len(m.cols))
        out["column"].append(col)
        out["dp"].append(e["dp"])
        out["u_abs"].append(e["u_abs"])
    return {k: np.array(v) for k, v in out.items()}


# --- the monotone displacement generator (stiffjax.displacement), from its specification:
# knots (0, 0) and the samples (running maxima along the press); between the two knots around
# the target the object is a power of the chosen column, Δθ = Δθ_a (Z_T / Z_a)^p with
# p = ln(Δθ_b/Δθ_a) / ln(Z_b/Z_a); below the first sample the column scaled through it;
# beyond the last sample the last segment's exponent (capped at EXPONENT_MAX) from the last
# sample.  Interpretation (the paper's Eq. 5 is a least-squares polynomial in ΔF): chosen by
# stiffjax so that Δθ_T is monotone, bracketed and continuous; this reference shares only
# that specification with the code.
EXPONENT_MAX = 4.0


def monotone(s_dF, s_dt, z_at, target):
    """Δθ_T for samples (s_dF, s_dt), ``z_at(F)`` the chosen column read at F."""
    F, T = [0.0], [0.0]
    for f, t in zip(s_dF, s_dt):
        F.append(max(F[-1], float(f)))
        T.append(max(T[-1], float(t)))
    n = len(s_dF)
    Z = [0.0] + [z_at(f) for f in F[1:]]
    zt = z_at(target)
    above = sum(1 for f in F[1:] if f <= target)
    if above == 0:  # first-contact segment: the column scaled through the first sample
        if Z[1] > 0:
            return min(max(T[1] * zt / Z[1], 0.0), T[1])
        return T[1] * target / F[1] if F[1] > 0 else T[1]
    a = min(above, n - 1)
    b = a + 1
    beyond = above == n
    if Z[a] > 0 and T[a] > 0 and np.log(Z[b] / Z[a]) > 1e-4:
        p = np.log(T[b] / T[a]) / np.log(Z[b] / Z[a])
        if beyond:
            return max(T[b] * (zt / Z[b]) ** min(p, EXPONENT_MAX), T[b])
        return min(max(T[a] * (zt / Z[a]) ** p, T[a]), T[b])
    if Z[b] > Z[a]:
        v = T[a] + (T[b] - T[a]) * (zt - Z[a]) / (Z[b] - Z[a])
    elif F[b] > F[a]:
        v = T[a] + (T[b] - T[a]) * (target - F[a]) / (F[b] - F[a])
    else:
        v = T[b]
    return max(v, T[b]) if beyond else min(max(v, T[a]), T[b])


def estimate_monotone(m, s_dF, s_dt, target, umbral, norm="training"):
    """:func:`estimate` with the monotone generator (column choice and DP as in the paper)."""
    e = estimate(m, s_dF, s_dt, target, umbral, norm=norm)
    j = e["column"]
    e["dtheta"] = monotone(s_dF, s_dt, lambda f: m.read(j, f), target)
    return e
