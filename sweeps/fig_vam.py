"""Figures of the motor command generator: Fig. 9 (GO signal) and Fig. 12 (tensions).

``python -m sweeps.fig_vam OUT_DIR`` or ``make_figures(out_dir)`` writes

* ``fig09_go.png`` / ``fig09_go.csv``: the GO modulator G(t) = t²/(A² + t²)
  for several A, and the fraction of the tension move it produces;
* ``fig12_tensions.png`` / ``fig12_tensions.csv``: agonist/antagonist
  tensions A1, A2 of the analytic closed loop grasping one object with
  F_T = 8 N, at the paper's K = 0.2 and at K = 0.5, with the joint angle and
  contact force they produce.
"""

from __future__ import annotations

import os
import sys

import jax
import jax.numpy as jnp
import numpy as np

from . import common

GO_AS = (0.05, 0.1, 0.2, 0.4)  # s
FIG12_KS = (0.2, 0.5)
FIG12_FT = 8.0  # N


def _write_csv(path, header, cols):
    common.atomic_csv(path, [dict(zip(header, row)) for row in zip(*cols)], header)


def go_data(t_end: float = 2.0, n: int = 801):
    """``(t, {A: G(t)}, {A: progress(t)})`` for :data:`GO_AS`."""
    from stiffjax.go import go_progress, go_signal

    t = np.linspace(0.0, t_end, n)
    g = {A: np.asarray(go_signal(t, A)) for A in GO_AS}
    p = {A: np.asarray(go_progress(t, A)) for A in GO_AS}
    return t, g, p


def tension_data(go_A: float = 0.1, t_end: float = 1.0):
    """One object grasped at each K of :data:`FIG12_KS`: ``(t, {K: GraspOut}, obj)``."""
    from stiffjax import laws, pipeline

    tmap = pipeline.analytic_map()
    vam = pipeline.learn_vam(jax.random.PRNGKey(1))
    # A power-law object of medium stiffness: 10 N at 6 mm, exponent 1.8.
    obj = laws.objects_from_params(
        jnp.array([laws.POWER]), jnp.array([10.0 / 6.0**1.8]), jnp.array([1.8])
    )
    outs = {
        K: pipeline.grasp(tmap, vam, obj, FIG12_FT, K, go_A=go_A, t_end=t_end, record_every=4)
        for K in FIG12_KS
    }
    return np.asarray(outs[FIG12_KS[0]].t), outs, obj


def make_figures(out_dir: str) -> list[str]:
    """Write Fig. 9 and Fig. 12 (PNG + CSV) into ``out_dir``; returns the paths."""
    plt = common.import_pyplot()

    os.makedirs(out_dir, exist_ok=True)
    paths = []

    # ---- Fig. 9: GO modulator.
    t, g, p = go_data()
    fig, (a0, a1) = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    for A in GO_AS:
        (line,) = a0.plot(t, g[A], label=f"A = {A:g} s")
        a1.plot(t, p[A], color=line.get_color(), label=f"A = {A:g} s (2 % at {5.29 * A:.2f} s)")
    a0.set(
        xlabel="time t [s]",
        ylabel="G(t)",
        ylim=(0, 1.02),
        title="GO modulator  G(t) = t² / (A² + t²)",
    )
    a1.set(
        xlabel="time t [s]",
        ylabel="fraction of tension move done",
        ylim=(0, 1.02),
        title="GO-gated tensions  dA/dt = G(t)/A · (A* − A)",
    )
    for a in (a0, a1):
        a.axhline(1.0, color="0.6", lw=0.8, ls=":")
        a.grid(alpha=0.3)
        a.legend(loc="lower right", fontsize=8)
    fig.suptitle("Fig. 9 — GO signal for several A (smaller A: faster, never overshoots)")
    png = os.path.join(out_dir, "fig09_go.png")
    common.save_png(fig, png, dpi=150)
    csv_path = os.path.join(out_dir, "fig09_go.csv")
    _write_csv(
        csv_path,
        ["t_s"] + [f"G_A{A:g}" for A in GO_AS] + [f"progress_A{A:g}" for A in GO_AS],
        [t] + [g[A] for A in GO_AS] + [p[A] for A in GO_AS],
    )
    paths += [png, csv_path]

    # ---- Fig. 12: tensions of the opponent controller.
    t, outs, _ = tension_data()
    fig, axes = plt.subplots(1, 3, figsize=(14, 4), constrained_layout=True)
    styles = {FIG12_KS[0]: "-", FIG12_KS[1]: "--"}
    for K, o in outs.items():
        ls = styles[K]
        axes[0].plot(t, np.asarray(o.A1[0]), ls, color="C0", label=f"A1 agonist, K = {K:g}")
        axes[0].plot(t, np.asarray(o.A2[0]), ls, color="C3", label=f"A2 antagonist, K = {K:g}")
        axes[1].plot(t, np.degrees(np.asarray(o.theta[0])), ls, color="C2", label=f"K = {K:g}")
        axes[2].plot(
            t,
            np.asarray(o.F[0]),
            ls,
            color="C1",
            label=f"K = {K:g}: {float(o.force[0]):.2f} N ({100 * float(o.rel_error[0]):.1f} %)",
        )
    axes[0].set(
        xlabel="time t [s]",
        ylabel="tension command [0..1]",
        title="Tensions for the joint opponent controller",
    )
    axes[1].set(xlabel="time t [s]", ylabel="joint angle θ from contact [deg]", title="Joint angle")
    axes[2].axhline(FIG12_FT, color="0.3", lw=0.8, ls=":", label=f"target F_T = {FIG12_FT:g} N")
    axes[2].set(xlabel="time t [s]", ylabel="contact force F [N]", title="Force on the object")
    for a in axes:
        a.grid(alpha=0.3)
        a.legend(fontsize=8, loc="best")
    fig.suptitle(
        "Fig. 12 — VAM + GO (A = 0.1 s) tensions on the analytic opponent-muscle finger, "
        "power-law object (10 N at 6 mm, n = 1.8)"
    )
    png = os.path.join(out_dir, "fig12_tensions.png")
    common.save_png(fig, png, dpi=150)
    header, cols = ["t_s"], [t]
    for K, o in outs.items():
        header += [f"A1_K{K:g}", f"A2_K{K:g}", f"theta_rad_K{K:g}", f"F_N_K{K:g}"]
        cols += [
            np.asarray(o.A1[0]),
            np.asarray(o.A2[0]),
            np.asarray(o.theta[0]),
            np.asarray(o.F[0]),
        ]
    csv_path = os.path.join(out_dir, "fig12_tensions.csv")
    _write_csv(csv_path, header, cols)
    paths += [png, csv_path]
    return paths


if __name__ == "__main__":
    for p in make_figures(sys.argv[1] if len(sys.argv) > 1 else "figures"):
        print(p)
