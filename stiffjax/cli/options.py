"""Flags several commands share: their argparse definitions, their checks, and the keywords
they become in the library's calls.

Every check runs before any file is read and names the flag (the library
would name its keyword).  :func:`estimator_options` is the one place that
turns flags into the estimator's keyword arguments: an estimator option the
command line grows (a new flag) is added there and reaches every estimate,
batch and stream the commands run.
"""

from __future__ import annotations

import argparse
import functools

import numpy as np

from ..displacement import GENERATORS
from ..estimator import UMBRAL_NORMS
from .errors import CliError

NOISE_HELP = (
    "force sensor noise std [N] (default: the map's, else 0): tolerate readings that noisy: dF "
    "down to -6 SIGMA counts as 0, a press's dF is its monotone (isotonic) fit, a back-off is a "
    "fall of 4 SIGMA sustained over 5 readings, a repeated dtheta is merged; a bag's contact "
    "point is fitted on the loading ramp (see --help-csv)"
)


def estimator_options(args) -> dict:
    """The estimator keywords of ``stiffjax estimate``/``stream``, for every library call they
    make (:func:`stiffjax.estimate`, :func:`stiffjax.estimate_batch`,
    :func:`stiffjax.run_stream`)."""
    return {"order": args.order, "norm": args.norm, "generator": args.generator}


def jitted(fn, **static):
    """``jax.jit(fn)`` with keyword arguments ``static`` bound (estimator options are
    strings and ints: static), compiled once per process per function and options."""
    return _jitted(fn, tuple(sorted(static.items())))


@functools.lru_cache(maxsize=16)
def _jitted(fn, static):
    import jax

    return jax.jit(functools.partial(fn, **dict(static)))


# ------------------------------------------------------------------ argparse
def add_noise(p: argparse.ArgumentParser) -> None:
    """--noise and --strict (every command)."""
    p.add_argument("--noise", type=float, default=None, metavar="SIGMA", help=NOISE_HELP)
    p.add_argument(
        "--strict",
        action="store_true",
        help="stop at the first press that cannot be used as it stands: refused for its "
        "readings, or (add) short of the map's range or a label the map has (default: skip it "
        "with a warning and list it in the output)",
    )


def add_estimator(p: argparse.ArgumentParser) -> None:
    """--force, --contact-force, --generator, --order, --norm, --extrapolate (``estimate`` and
    ``stream``)."""
    p.add_argument(
        "--force",
        type=float,
        default=None,
        help="desired grasp force F_T [N] (of every object); required unless the CSV input has "
        "object and force columns (a target per object)",
    )
    p.add_argument(
        "--contact-force",
        type=float,
        default=None,
        metavar="F0",
        help="F_0 the samples' dF is measured from (target dF = F_T - F_0; default: the map's, "
        "else 0); in a bag also the force at which contact begins (see --help-csv)",
    )
    p.add_argument(
        "--generator",
        choices=GENERATORS,
        default="monotone",
        help="the joint displacement generator, one of %(choices)s: monotone (default; the "
        "estimate never falls as the target rises and lies between the samples around it) or "
        "paper (Eqs. 5-6 as written, with --order)",
    )
    p.add_argument(
        "--order",
        type=int,
        default=2,
        help="with --generator paper: number of polynomial coefficients of Eq. 5 fitted through "
        "the samples' errors, not the degree: 1 = a constant, 2 = a straight line (default), "
        "3 = a parabola; at most the number of samples",
    )
    p.add_argument(
        "--norm",
        choices=UMBRAL_NORMS,
        default="training",
        help="what U = 100%% stands for, one of %(choices)s (default %(default)s; "
        "see stiffjax.umbral_unit)",
    )
    p.add_argument(
        "--extrapolate",
        action="store_true",
        help="allow samples and target above the learned dF range (flagged in the status)",
    )


def add_bag(p: argparse.ArgumentParser, *, contact_force: bool, samples: bool) -> None:
    """The flags that read a ROS 2 bag (see ``stiffjax --help-csv``)."""
    g = p.add_argument_group(
        "ROS 2 bags (INPUT a bag folder, .mcap or .db3 file; needs stiffjax[ros])"
    )
    g.add_argument(
        "--joint-topic",
        default=None,
        metavar="TOPIC",
        help="sensor_msgs/msg/JointState topic (default: the bag's only one)",
    )
    g.add_argument(
        "--joint",
        default=None,
        metavar="NAME",
        help="the pressing joint's name in it (default: its only joint)",
    )
    g.add_argument(
        "--force-topic",
        default=None,
        metavar="TOPIC",
        help="geometry_msgs/msg/WrenchStamped, geometry_msgs/msg/Wrench or std_msgs/msg/Float64 "
        "force topic (default: the bag's only one)",
    )
    g.add_argument(
        "--axis",
        default=None,
        choices=("x", "y", "z", "-x", "-y", "-z"),
        help="the wrench's force component that presses the object, negated with a '-' "
        "written --axis=-z (default z; for a Float64 topic only the sign counts)",
    )
    if contact_force:
        g.add_argument(
            "--contact-force",
            type=float,
            default=None,
            metavar="F0",
            help="force [N] at which contact begins: a press starts where the force rises "
            "through F0 and its dF is measured from F0 (default 0)",
        )
    if samples:
        g.add_argument(
            "--samples",
            dest="n_samples",
            type=int,
            default=None,
            metavar="N",
            help="initial samples per press: its readings at N force levels F0 + span x "
            "dF_max x k/N, k = 1..N (stiffjax.force_levels; default 3)",
        )
        g.add_argument(
            "--sample-span",
            type=float,
            default=None,
            metavar="SPAN",
            help="fraction of the map's range dF_max the samples cover (default 0.5)",
        )


def add_units(p: argparse.ArgumentParser) -> None:
    """--force-unit, --dtheta-unit of the commands that read a map (``add``, ``estimate``,
    ``stream``): the map's by default, refused when another."""
    p.add_argument(
        "--force-unit",
        default=None,
        metavar="UNIT",
        help="the input's force unit (default: the map's); a unit other than the one the map "
        "was learned in is refused",
    )
    p.add_argument(
        "--dtheta-unit",
        default=None,
        metavar="UNIT",
        help="the input's joint unit (default: the map's); a unit other than the one the map "
        "was learned in is refused",
    )


# ------------------------------------------------------------------ checks
def check_noise(args) -> float:
    noise = 0.0 if args.noise is None else args.noise
    if not (np.isfinite(6.0 * noise) and noise >= 0):
        raise CliError(f"--noise must be a sensor noise std >= 0 [N], got {args.noise}.")
    return float(noise)


def contact_force(args) -> float:
    """--contact-force F0 (0 when not given)."""
    return float(getattr(args, "contact_force", None) or 0.0)


def check_estimator(args) -> None:
    """--force, --contact-force, --order (``--umbral`` is each command's own)."""
    if args.force is not None and not (np.isfinite(args.force) and args.force > 0):
        raise CliError(f"--force must be a positive, finite force [N], got {args.force}.")
    f0 = contact_force(args)
    if not np.isfinite(f0):
        raise CliError(f"--contact-force must be a finite force [N], got {f0}.")
    if args.force is not None and args.force <= f0:
        raise CliError(
            f"--force {args.force:g} must be above --contact-force {f0:g}: "
            "the target is the increment F_T - F_0 from first contact."
        )


def check_order(args) -> None:
    if args.order != 2 and args.generator != "paper":
        raise CliError(
            f"--order {args.order} sets Eq. 5's least-squares polynomial, which only "
            "--generator paper uses (the monotone generator interpolates the samples): add "
            "--generator paper, or leave --order at 2."
        )
    if args.order < 1:
        raise CliError(
            "--order must be >= 1 (the number of polynomial coefficients of Eq. 5: 1 = a "
            f"constant, 2 = a straight line), got {args.order}."
        )


def check_umbral(value: float, flag: str = "--umbral") -> float:
    if not (np.isfinite(value) and value >= 0):
        raise CliError(
            f"{flag} must be a finite percentage >= 0 (U; 0 = every object is novel), got {value}."
        )
    return float(value)


def check_points(args) -> None:
    if args.points != 0 and args.points < 2:
        raise CliError(
            "--points must be >= 2 (readings per press; 0 = the longest press's), got "
            f"{args.points}."
        )


BAG_ONLY = ("joint_topic", "joint", "force_topic", "axis", "n_samples", "sample_span")


def check_bag(
    args, path: str, bag: bool, noise: float, contact_bag_only: bool = False, pre: bool = False
) -> None:
    """Bag flags on a bag, not on a CSV file; a contact force above the noise.

    ``contact_bag_only``: the command's --contact-force reads bags only
    (``learn``, ``add``: their CSV gives increments from contact).  ``pre``:
    the flags as given, before the map's reading settings fill those not
    given (:func:`stiffjax.cli.provenance.apply`): each value alone is
    checked, not F0 against σ (the map may hold either).
    """
    names = BAG_ONLY + (("contact_force",) if contact_bag_only else ())
    given = [name for name in names if getattr(args, name, None) is not None]
    if not bag:
        if given:
            flag = "--" + {"n_samples": "samples"}.get(given[0], given[0]).replace("_", "-")
            raise CliError(
                f"{flag} reads a ROS 2 bag, and {path} is not one (a bag folder, .mcap or .db3 "
                f"file): drop {flag}, or pass the bag."
            )
        return
    f0 = getattr(args, "contact_force", None) or 0.0
    if not np.isfinite(f0):
        raise CliError(f"--contact-force must be a finite force [N], got {f0}.")
    if not pre and noise > 0 and f0 <= 4.0 * noise:
        raise CliError(
            f"--contact-force {f0:g} is within 4 sigma = {4.0 * noise:g} of a resting sensor's "
            f"0: noise alone would start contacts in {path}; set --contact-force above "
            f"{4.0 * noise:g} (the sensor tared to 0 off contact)."
        )
    if getattr(args, "n_samples", None) is not None and args.n_samples < 2:
        raise CliError(f"--samples must be >= 2 (initial samples per press), got {args.n_samples}.")
    span = getattr(args, "sample_span", None)
    if span is not None and not (np.isfinite(span) and 0 < span <= 1):
        raise CliError(
            f"--sample-span must be in (0, 1] (the fraction of the map's range), got {span}."
        )


def check_bag_target(args, path: str, bag: bool) -> None:
    """A bag has no force column: its presses' target is --force."""
    if bag and args.force is None:
        raise CliError(
            f"--force is required for {path}: the desired grasp force F_T [N] of every press."
        )
