"""The baselines study's one-screen summary tables and its four-panel figure."""

from __future__ import annotations

import io

import numpy as np

from stiffjax import laws

from . import common
from .baseline_methods import FIT_NAMES, map_label, method_names


def _family_groups(args) -> tuple:
    """The family groups of the tables and plots: the object source's families."""
    if getattr(args, "source", "law") == "physics":
        return common.PHYSICS_FAMILIES
    return laws.FAMILIES


def _pick(rows, **kw):
    return [r for r in rows if all(r[k] == v for k, v in kw.items())]


def summary(rows, args, wall) -> str:
    """The one-screen summary (also returned as text)."""
    names = method_names(args.umbral_values)
    ref = dict(noise_N=args.ref_noise, n_samples=args.ref_samples)
    out = io.StringIO()

    def table(title, cols, body):
        widths = [max(len(c), *(len(b[i]) for b in body)) for i, c in enumerate(cols)]
        print(title, file=out)
        print(
            "  ".join(
                c.rjust(w) if i else c.ljust(w) for i, (c, w) in enumerate(zip(cols, widths))
            ),
            file=out,
        )
        for b in body:
            print(
                "  ".join(
                    v.rjust(w) if i else v.ljust(w) for i, (v, w) in enumerate(zip(b, widths))
                ),
                file=out,
            )
        print(file=out)

    f = lambda v, p=1: "-" if v is None else (f"{v:.{p}f}" if abs(v) < 1e4 else f"{v:.2e}")
    body = []
    for name in names:
        r = _pick(rows, method=name, group="all", **ref)[0]
        body.append(
            [
                name,
                f(r["disp_err_median_percent"], 2),
                f(r["disp_err_p95_percent"]),
                f(r["force_err_median_percent"], 2),
                f(r["force_err_p95_percent"]),
                f(r["extra_presses_per_object"], 2),
                "-" if r["estimates_per_s"] is None else f"{r['estimates_per_s']:.2e}",
            ]
        )
    stream = _pick(rows, method=map_label(args.umbral_values[0]), group="all", **ref)[0][
        "stream_objects_per_s"
    ]
    body.append(["(map stream)", "", "", "", "", "", "-" if stream is None else f"{stream:.2e}"])
    table(
        f"Baselines on {args.platform} ({args.mode} control), {args.objects} objects x "
        f"{args.seeds} seeds, "
        f"noise {args.ref_noise:g} N, n={args.ref_samples}; errors in %, wall {wall:.0f} s -> "
        f"{args.out}",
        ["method", "dθ med", "dθ p95", "F med", "F p95", "extra press", "est/s"],
        body,
    )

    groups = (
        *_family_groups(args),
        "in_envelope",
        "out_envelope",
        "interpolate",
        "extrapolate",
        "familiar",
    )
    short = {
        "in_envelope": "in-env",
        "out_envelope": "out-env",
        "interpolate": "interp",
        "extrapolate": "extrap",
        "exponential": "expo",
        "familiar": "famil.",
    }
    body = []
    for name in names:
        vals = []
        for g in groups:
            r = _pick(rows, method=name, group=g, **ref)
            vals.append(f(r[0]["disp_err_median_percent"], 2) if r else "-")
        body.append([name] + vals)
    table(
        "Median dθ error % by object group (same condition; famil. = trained family inside the "
        "envelope)",
        ["method"] + [short.get(g, g) for g in groups],
        body,
    )

    body = []
    for name in names:
        vals = [
            f(
                _pick(rows, method=name, group="all", noise_N=x, n_samples=args.ref_samples)[0][
                    "disp_err_median_percent"
                ],
                2,
            )
            for x in args.noise_levels
        ]
        vals += [
            f(
                _pick(rows, method=name, group="all", noise_N=args.ref_noise, n_samples=k)[0][
                    "disp_err_median_percent"
                ],
                2,
            )
            for k in args.sample_counts
        ]
        body.append([name] + vals)
    table(
        f"Median dθ error %: vs noise (n={args.ref_samples}) | vs n (noise {args.ref_noise:g} N)",
        ["method"]
        + [f"σ={x:g}N" for x in args.noise_levels]
        + [f"n={k}" for k in args.sample_counts],
        body,
    )
    return out.getvalue()


def plot(rows, path, args):
    plt = common.import_pyplot()

    names = method_names(args.umbral_values)
    style = {
        name: ("o-" if name in FIT_NAMES else ("s--" if name == "nearest_curve" else "^:"))
        for name in names
    }
    fig, ax = plt.subplots(2, 2, figsize=(12, 8.5))
    a, b, c, d = ax.ravel()
    colour = {name: plt.cm.tab20(i % 20) for i, name in enumerate(names)}
    for name in names:
        ys = [
            _pick(rows, method=name, group="all", noise_N=x, n_samples=args.ref_samples)[0][
                "disp_err_median_percent"
            ]
            for x in args.noise_levels
        ]
        a.plot(
            args.noise_levels,
            np.maximum(ys, 1e-4),
            style[name],
            color=colour[name],
            label=name,
            ms=4,
        )
        ys = [
            _pick(rows, method=name, group="all", noise_N=args.ref_noise, n_samples=k)[0][
                "disp_err_median_percent"
            ]
            for k in args.sample_counts
        ]
        b.plot(args.sample_counts, np.maximum(ys, 1e-4), style[name], color=colour[name], ms=4)
    a.set(
        xlabel="sensor noise std [N]",
        ylabel="median |Δθ_T error| (%), 0 drawn at 1e-4",
        yscale="log",
        title=f"(a) error vs noise, n = {args.ref_samples}",
    )
    b.set(
        xlabel="initial samples n",
        ylabel="median |Δθ_T error| (%)",
        yscale="log",
        title=f"(b) error vs n, noise {args.ref_noise:g} N",
    )
    a.legend(fontsize=7, ncol=2, title="rls_* overlap their batch fits (λ = 1)", title_fontsize=7)
    groups = (*_family_groups(args), "in_envelope", "out_envelope", "extrapolate")
    width = 0.8 / len(names)
    for i, name in enumerate(names):
        ys = []
        for g in groups:
            r = _pick(
                rows, method=name, group=g, noise_N=args.ref_noise, n_samples=args.ref_samples
            )
            ys.append(r[0]["disp_err_median_percent"] if r else np.nan)
        c.bar(
            np.arange(len(groups)) + (i - len(names) / 2) * width,
            np.maximum(ys, 1e-4),
            width,
            color=colour[name],
        )
    c.set_xticks(np.arange(len(groups)), groups, fontsize=8)
    c.set(yscale="log", ylabel="median |Δθ_T error| (%)", title="(c) by object group")
    for name in names:
        r = _pick(
            rows, method=name, group="all", noise_N=args.ref_noise, n_samples=args.ref_samples
        )[0]
        d.scatter(
            r["extra_presses_per_object"], r["disp_err_p95_percent"], color=colour[name], s=30
        )
        d.annotate(
            name,
            (r["extra_presses_per_object"], r["disp_err_p95_percent"]),
            fontsize=7,
            xytext=(3, 3),
            textcoords="offset points",
        )
    d.set(
        yscale="log",
        xlabel="extra full learning presses per object",
        ylabel="p95 |Δθ_T error| (%)",
        title="(d) accuracy vs cost",
    )
    for x in ax.ravel():
        x.grid(alpha=0.3)
    fig.suptitle(
        f"Baselines vs topographic map — {args.platform}, {args.mode} control, "
        f"{args.objects} objects × {args.seeds} seeds"
    )
    fig.tight_layout()
    common.save_png(fig, path, dpi=110)
