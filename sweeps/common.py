"""Shared plumbing of the sweep scripts: run folders, atomic files, resume, progress.

A run folder holds its deliverables at the top (the CSV, ``config.json`` with
every option, versions, device and seed, figures, ``timing.json``) and, in
``units/``, one ``.npz`` per finished unit of work.  A rerun with the same options finds
those files and skips their work; a rerun with other options into the same
folder is refused (the results would mix).  Every file is written through a
temporary file and ``os.replace``, so Ctrl-C loses only the unit in flight.
"""

from __future__ import annotations

import csv
import fcntl
import functools
import io
import json
import os
import platform
import sys
import zipfile
from collections.abc import Callable, Iterable

import numpy as np

from stiffjax.io import atomic_write_bytes


def enable_compilation_cache(path=None):
    """Turn on JAX's persistent compilation cache (reruns skip XLA compiles).

    Every program is cached, however quick its compile: besides the big
    ones (the MJX press program, the stream sweep) a sweep still runs a few
    dozen small programs once each (object draws, key splits, learning the
    map, fitting the policy), which take 10-200 ms each to compile on a CPU
    (more on a GPU) and a few milliseconds to load.
    """
    import jax

    path = path or os.environ.get(
        "STIFFJAX_JAX_CACHE", os.path.join(os.path.expanduser("~"), ".cache", "stiffjax-jax")
    )
    try:
        jax.config.update("jax_compilation_cache_dir", path)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    except Exception:  # an older/newer JAX without these options: run uncached
        pass


@functools.cache
def _ahead():
    import concurrent.futures

    return concurrent.futures.ThreadPoolExecutor(max_workers=1, thread_name_prefix="stiffjax-ahead")


def compile_ahead(jitted, *args, **kwargs):
    """``jitted.lower(*args, **kwargs).compile()`` in a background thread.

    A sweep knows the shapes of its later programs (learning the map,
    fitting the policy, the stream sweep) before it has their inputs: their
    compiles then overlap with its other work, and the later call with
    arguments of those shapes finds the program in the jit's cache.  Fire
    and forget: a failure (or shapes that turn out different) only means
    the call compiles, or raises, in the foreground as it would have.
    ``args`` may hold ``jax.ShapeDtypeStruct`` leaves.
    """
    return in_background(lambda: jitted.lower(*args, **kwargs).compile())


def in_background(fn):
    """Run ``fn()`` in the sweep's background thread, after the work already
    queued there (fire and forget: an exception is dropped, the foreground
    redoes that work when it needs it)."""

    def work():
        try:
            fn()
        except Exception:  # noqa: BLE001 -- the foreground call reports it
            pass

    return _ahead().submit(work)


def exit_now(code: int = 0):
    """End a command whose results are written, without the interpreter's teardown.

    Tearing down the accelerator runtime at exit (XLA's client and its device memory,
    Warp's CUDA context and captured graphs) holds nothing a finished run needs and took
    ~3.5 s of a held physics Fig. 6 on an H200 host (0.9 s on a CPU).  This waits for the
    work queued in the background threads (compiles writing the persistent cache, stored
    traces), flushes stdout and stderr and leaves with ``os._exit(code)``.  One process of
    several (``jax.process_count() > 1``) exits normally: its distributed runtime's shutdown
    is a barrier the others wait on.  Call it only from a command's ``__main__``, after its
    ``main()`` returned (an error exits the usual way)."""
    import jax

    if jax.process_count() > 1:
        raise SystemExit(code)
    traces = sys.modules.get("sims.trace_cache")  # (a sweep of MJX platforms imported it)
    for pool in (_ahead, *([traces._background] if traces else [])):
        if pool.cache_info().currsize:  # (created: its queued work finishes first)
            pool().shutdown(wait=True)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def import_pyplot():
    """``matplotlib.pyplot`` on the file-only Agg backend (importing it takes ~0.4 s)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def versions() -> dict:
    import jax

    out = {
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "jax": jax.__version__,
        "numpy": np.__version__,
    }
    try:
        import stiffjax

        out["stiffjax"] = stiffjax.__version__
    except Exception:
        pass
    try:
        import mujoco

        out["mujoco"] = mujoco.__version__
    except Exception:
        out["mujoco"] = None
    devs = jax.devices()
    out["devices"] = [str(d) for d in devs]
    out["device_kind"] = devs[0].device_kind if devs else None
    return out


def atomic_json(path, obj):
    atomic_write_bytes(
        path, (json.dumps(obj, indent=2, sort_keys=True, default=_jsonable) + "\n").encode()
    )


def _jsonable(x):
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.floating,)):
        return float(x)
    if isinstance(x, np.ndarray):
        return x.tolist()
    return str(x)


def atomic_npz(path, **arrays):
    buf = io.BytesIO()
    np.savez(buf, **{k: np.asarray(v) for k, v in arrays.items()})
    atomic_write_bytes(path, buf.getvalue())


def load_npz(path) -> dict:
    with np.load(path, allow_pickle=False) as f:
        return {k: f[k] for k in f.files}


def error_percentile(errors, q: float) -> float:
    """The ``q``-th percentile of ``errors`` with every non-finite entry an infinite error.

    Linear between ranks, as :func:`numpy.percentile`, whose value it returns where no infinite
    entry takes part; where the rank lands on an infinite entry, or between a finite one and an
    infinite one, the percentile is ``inf`` (NumPy gives NaN there: ``inf - inf``).  NaN entries
    (a flagged estimate, an unreached force) count as ``inf``.  No entries: NaN.
    """
    x = np.sort(np.where(np.isfinite(errors), np.asarray(errors, np.float64), np.inf).ravel())
    n = x.size
    if n == 0:
        return float("nan")
    h = (n - 1) * (float(q) / 100.0)
    lo = int(np.floor(h))
    hi = min(lo + 1, n - 1)
    if np.isinf(x[lo]) or (h > lo and np.isinf(x[hi])):
        return float("inf")
    top = x[hi] if h > lo else x[lo]  # the largest entry taking part; those above it don't count
    return float(np.percentile(np.minimum(x, top), q))


# What reading a damaged or cut resume unit raises (np.load of an .npz, or its member arrays)
UNIT_ERRORS = (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile)


def load_unit(path) -> dict:
    """A saved resume unit's arrays.

    Raises:
      SystemExit: ``error: resume unit PATH is damaged (...): delete it to recompute it, or
        pass --fresh``.
    """
    try:
        return load_npz(path)
    except UNIT_ERRORS as e:
        refuse(
            f"resume unit {path} is damaged ({type(e).__name__}: {e}): delete it to "
            "recompute it, or pass --fresh"
        )


def atomic_csv(path, rows: list[dict], columns: list[str]):
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=columns, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: _fmt(r.get(k)) for k in columns})
    atomic_write_bytes(path, buf.getvalue().encode())


def save_png(fig, path, dpi: int = 120):
    """Write a matplotlib figure as PNG atomically and close it."""
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())


def _fmt(v):
    if isinstance(v, (float, np.floating)):
        return f"{float(v):.6g}"
    return v


def refuse(message: str):
    """Stop a sweep with ``error: <message>`` (one line; :func:`run_cli` exits with status 2)."""
    raise SystemExit(f"error: {message}")


CONFIG = "config.json"
CLEARING = ".clearing"  # present while --fresh removes a folder's results
# What a sweep writes at the top of its folder (besides config.json): removed by --fresh.
DELIVERABLE_SUFFIXES = (".csv", ".png", ".pdf", ".svg", ".json")


def _make_folder(out: str):
    """``os.makedirs(out)`` with a one-line refusal naming what to fix."""
    if os.path.exists(out) and not os.path.isdir(out):
        refuse(f"--out {out} is a file, not a folder: pass a folder (new or a sweep's) to --out")
    try:
        os.makedirs(out, exist_ok=True)
    except OSError as e:
        refuse(f"cannot create --out {out} ({e.strerror}): pass a folder you can write")


def _cannot_write(out: str, e: OSError):
    where = f" ({e.filename})" if e.filename and os.fspath(e.filename) != out else ""
    refuse(f"cannot write in --out {out}{where}: {e.strerror}; pass a folder you can write")


def _open_dir(path: str) -> int:
    """A descriptor of folder ``path``, to ``flock`` (a lock that adds no file to it)."""
    return os.open(path, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))


class RunFolder:
    """A sweep's output folder with resumable, atomically written units.

    Deliverables (the CSV, ``config.json``, figures, ``timing.json``) sit at
    the top of the folder; the resume units in its ``units/`` subfolder.

    Opening claims the folder: under an exclusive ``flock`` of the folder the
    options are compared with ``config.json`` and written there, so of two
    runs started at once into one folder with other options one is refused
    before either writes a unit.  Every run then holds a shared ``flock`` of
    ``units/`` until it ends (a process's locks go with it, however it ends;
    neither lock adds a file to the folder): runs of
    the same options share the folder (their units and CSV are the same
    bytes, each written atomically), and ``fresh`` clears a folder only when
    no other run holds it.  Clearing marks the folder (``.clearing``) first,
    removes ``config.json``, then the old deliverables and units, and writes
    the new ``config.json`` last; a run that finds the mark (an interrupted
    clearing) finishes it before anything else, so old results never sit
    beside a new ``config.json``.

    Args:
      out: the folder.
      config: options that determine the results (compared on resume).
      extra: information recorded but not compared (versions, device...).
      fresh: discard the folder's results (deliverables and units) when its
        options differ or its ``config.json`` is damaged, instead of refusing.

    Raises:
      SystemExit: ``error: ...``, one line naming what to fix: ``out`` is a
        file or cannot be written, it holds a sweep of other options (or a
        damaged ``config.json``) and ``fresh`` is off, or ``fresh`` would
        clear a folder another run is using.
    """

    def __init__(self, out: str, config: dict, extra: dict | None = None, fresh: bool = False):
        self.out = out
        self.units_dir = os.path.join(out, "units")
        self.computed = 0
        self._run_lock = None
        self.config = json.loads(json.dumps(config, default=_jsonable))
        self.extra = dict(extra or {})
        _make_folder(out)
        try:
            os.makedirs(self.units_dir, exist_ok=True)
        except OSError as e:
            _cannot_write(out, e)
        claim = _open_dir(out)
        self._run_lock = _open_dir(self.units_dir)
        try:
            fcntl.flock(claim, fcntl.LOCK_EX)
            self._claim(fresh)
        except OSError as e:
            self.close()
            _cannot_write(out, e)
        except BaseException:
            self.close()
            raise
        finally:
            os.close(claim)  # (releases the claim lock)

    def _claim(self, fresh: bool):
        if os.path.exists(self.path(CLEARING)):  # an interrupted --fresh: finish it first
            self._clear()
        old, damage = None, None
        try:
            with open(self.path(CONFIG)) as f:
                old = json.load(f)
            if not isinstance(old, dict) or not isinstance(old.get("options", {}), dict):
                damage = "not a sweep's config (no options object)"
        except FileNotFoundError:
            pass
        except (OSError, ValueError) as e:
            damage = f"{type(e).__name__}: {e}"
        if damage is not None:
            if not fresh:
                refuse(
                    f"{self.path(CONFIG)} is damaged ({damage}): pass --fresh to discard this "
                    "folder's results, or use another --out"
                )
            self._clear()
        elif old is not None:
            old = old.get("options", {})
            diff = sorted(
                k for k in set(old) | set(self.config) if old.get(k) != self.config.get(k)
            )
            if diff and not fresh:
                refuse(
                    f"{self.out} holds a sweep with other options (differs in: "
                    f"{', '.join(diff)}). Use another --out, or --fresh to discard it."
                )
            if diff:
                self._clear()
        fcntl.flock(self._run_lock, fcntl.LOCK_SH)  # (from exclusive, if it cleared)
        atomic_json(self.path(CONFIG), {"options": self.config, **self.extra})
        if os.path.exists(self.path(CLEARING)):
            os.unlink(self.path(CLEARING))

    def _clear(self):
        """Remove the folder's results (under the exclusive run lock; see the class notes)."""
        try:
            fcntl.flock(self._run_lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            refuse(
                f"another sweep is running in {self.out}: wait for it to end before --fresh "
                "clears it, or use another --out"
            )
        atomic_write_bytes(self.path(CLEARING), b"")
        if os.path.exists(self.path(CONFIG)):
            os.unlink(self.path(CONFIG))
        for folder, suffixes in ((self.out, DELIVERABLE_SUFFIXES), (self.units_dir, (".npz",))):
            if not os.path.isdir(folder):
                continue
            for name in os.listdir(folder):
                p = os.path.join(folder, name)
                stale = name.startswith(".tmp-") or (
                    name.endswith(suffixes) and not name.startswith(".")
                )
                if stale and os.path.isfile(p):
                    os.unlink(p)

    def close(self):
        """Release the folder (also done when the process ends)."""
        if self._run_lock is not None:
            os.close(self._run_lock)
            self._run_lock = None

    def __del__(self):
        if getattr(self, "_run_lock", None) is not None:
            self.close()

    def record(self, **extra):
        """Add information learned after opening (a fitted model...) to ``config.json``,
        atomically."""
        self.extra.update(extra)
        atomic_json(self.path(CONFIG), {"options": self.config, **self.extra})

    def path(self, name: str) -> str:
        """A deliverable's path (top of the folder)."""
        return os.path.join(self.out, name)

    def unit_path(self, name: str) -> str:
        """Resume unit ``name``'s file (in ``units/``)."""
        return os.path.join(self.units_dir, name + ".npz")

    def unit(self, name: str, compute: Callable[[], dict]) -> dict:
        """Load unit ``name`` if saved, else compute it and save it atomically.

        Raises:
          SystemExit: ``error: ...`` naming a saved unit that cannot be read.
        """
        p = self.unit_path(name)
        if os.path.exists(p):
            return load_unit(p)
        result = {k: np.asarray(v) for k, v in compute().items()}
        atomic_npz(p, **result)
        self.computed += 1
        # Test hook: simulate Ctrl-C after N freshly computed units.
        if self.computed == int(os.environ.get("STIFFJAX_ABORT_AFTER_UNITS", "0") or 0):
            raise KeyboardInterrupt(f"STIFFJAX_ABORT_AFTER_UNITS={self.computed}")
        return result

    def has(self, name: str) -> bool:
        return os.path.exists(self.unit_path(name))


# Device bytes one object of an MJX simulation chunk keeps resident until the chunk is read
# back (sims.program.run dispatches all its calls first): its PressJob and PressResult, ~0.7 kB,
# with margin.  The press program's own working set is fixed by its call size, not by the chunk.
CHUNK_BYTES_PER_OBJECT = 2048
TRAIN_ENGINES = ("auto", "mjx", "c")  # --train-engine
CPU_CHUNK = 256  # objects per simulation chunk on a CPU (progress and resume granularity)


def choose_chunk(call_size: int | None, objects: int, previous: int | None = None):
    """Objects per simulation chunk of an MJX sweep when ``--chunk`` is 0: ``(chunk, why)``.

    On a CPU, :data:`CPU_CHUNK`.  On an accelerator, as many as a quarter of
    the device's free memory holds at :data:`CHUNK_BYTES_PER_OBJECT` each, in
    whole calls of the press program (``call_size`` objects each: a chunk
    smaller than that is padded up to it and pays for a whole call), and at
    most all of them: a sweep of 65,536 objects on an H200 took 52.8 s to
    simulate in chunks of 256 (each one padded call of 16,384) and 1.2 s in one.
    ``previous``, a choice recorded in the run folder being resumed, is kept:
    the chunk sets the sensor-noise keys, so a resume must not change it.
    """
    import jax

    if previous:
        return int(previous), "recorded in the run folder (resumed)"
    dev = jax.devices()[0]
    if dev.platform == "cpu" or not call_size:
        return min(objects, CPU_CHUNK), f"CPU default ({CPU_CHUNK})"
    stats = dev.memory_stats() or {}
    limit = stats.get("bytes_limit")
    if not limit or jax.process_count() > 1:  # (processes must agree: no free-memory reading)
        return objects, f"all objects ({dev.device_kind})"
    free = limit - stats.get("bytes_in_use", 0)
    fits = int(0.25 * free // CHUNK_BYTES_PER_OBJECT) // call_size * call_size
    chunk = min(objects, max(call_size, fits))
    return chunk, (
        f"{dev.device_kind}: {free / 2**30:.1f} GiB free, {CHUNK_BYTES_PER_OBJECT} B/object, "
        f"calls of {call_size}"
    )


def recorded(out: str, options: dict, key: str):
    """``key`` from ``out/config.json`` when that folder holds a sweep of these options
    (one a rerun resumes), else None."""
    try:
        with open(os.path.join(out, "config.json")) as f:
            cfg = json.load(f)
    except (OSError, ValueError):
        return None
    same = cfg.get("options") == json.loads(json.dumps(options, default=_jsonable))
    return cfg.get(key) if same else None


def progress(iterable: Iterable, total: int | None = None, desc: str = "", enable: bool = True):
    """tqdm progress bar when available and wanted, else the plain iterable."""
    if not enable:
        return iterable
    try:
        from tqdm.auto import tqdm

        return tqdm(iterable, total=total, desc=desc, leave=False, dynamic_ncols=True)
    except ImportError:  # pragma: no cover
        return iterable


def parse_floats(text: str) -> list[float]:
    try:
        return [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise SystemExit(f"error: expected comma-separated numbers, got {text!r}") from None


# A sweep's platforms: the exact reference laws and the MJX robots of sims.PLATFORMS.
SWEEP_PLATFORMS = ("analytic", "gripper", "finger")

# The options several sweeps share, declared once: ``add_options(parser, name, ...)``
# adds them (a sweep may give its own default), ``check_shared_options`` checks them.
SHARED_OPTIONS = {
    "platform": (
        ("--platform",),
        dict(
            default="analytic",
            choices=SWEEP_PLATFORMS,
            help="analytic = exact reference laws (no MuJoCo); gripper/finger = MJX robots "
            "(the sims package)",
        ),
    ),
    "seed": (("--seed",), dict(type=int, default=0, help="base random seed (every draw's key)")),
    "train": (("--train",), dict(type=int, default=8, help="training objects of the map")),
    "samples": (("--samples",), dict(type=int, default=3, help="initial samples per object")),
    "mode": (
        ("--mode",),
        dict(
            choices=("position", "force"),
            default="position",
            help="sampling: position control (Eqs. 1-2) or force control (fixed ΔF levels)",
        ),
    ),
    "generator": (
        ("--generator",),
        dict(
            choices=("monotone", "paper"),
            default="monotone",
            help="the joint displacement generator: monotone (Δθ_T never falls as ΔF_T rises, "
            "lies between the samples around it) or paper (Eqs. 5-6 as written); see "
            "stiffjax.displacement",
        ),
    ),
    "order": (
        ("--order",),
        dict(
            type=int,
            default=2,
            help="with --generator paper: Eq. 5's number of polynomial coefficients (2 = line)",
        ),
    ),
    "sensing": (
        ("--sensing",),
        dict(
            choices=("moving", "held"),
            default="moving",
            help="physics objects: read the learning presses and samples while pressing "
            "(moving) or settled, stop by stop (held); see sims.learning_curves",
        ),
    ),
    "impl": (
        ("--impl",),
        dict(
            choices=("auto", "jax", "warp"),
            default="auto",
            help="physics objects: the MJX implementation that steps the presses (warp: NVIDIA "
            "Warp's kernels, pip install warp-lang; see sims.impl; auto: warp on a GPU where "
            "Warp is installed, else jax)",
        ),
    ),
    "train_engine": (
        ("--train-engine",),
        dict(
            choices=TRAIN_ENGINES,
            default="auto",
            help="physics objects: what presses the map's training objects: mjx (the press "
            "program), or c (MuJoCo C, float64, in a worker process started first, while the "
            "accelerator loads: a few long held presses are latency-bound, sims.cworker); "
            "auto: c for held sensing on one accelerator (--devices 1), else mjx",
        ),
    ),
    "noise": (("--noise",), dict(type=float, default=0.01, help="sensor noise std [N]")),
    "resolution": (
        ("--resolution",),
        dict(type=float, default=0.005, help="sensor resolution [N] (0 = none)"),
    ),
    "saturation": (("--saturation",), dict(type=float, default=25.0, help="sensor saturation [N]")),
    "max_force": (
        ("--max-force",),
        dict(type=float, default=10.0, help="top of the learned force range [N]"),
    ),
    "targets": (
        ("--targets",),
        dict(default="0.1,0.95", help="target ΔF_T range as fractions of --max-force"),
    ),
    "families": (
        ("--families",),
        dict(
            default="power,exponential",
            help="object families: laws (power, exponential, linear) or, on gripper/finger, "
            "physics objects (foam, layered, viscoelastic)",
        ),
    ),
    "rows": (("--rows",), dict(type=int, default=64, help="map rows (ΔF grid)")),
    "points": (("--points",), dict(type=int, default=32, help="points per learning press")),
    "fresh": (
        ("--fresh",),
        dict(action="store_true", help="discard an existing folder's results if options differ"),
    ),
    "no_progress": (("--no-progress",), dict(action="store_true", help="no progress bars")),
    "strict": (
        ("--strict",),
        dict(
            action="store_true",
            help="stop at a training press that cannot finish (default: name it, leave it out "
            "of the map)",
        ),
    ),
    "plot": (
        ("--no-plot",),
        dict(dest="plot", action="store_false", help="skip the figures (the CSV is written)"),
    ),
}


def add_options(parser, *names, **defaults):
    """Add the shared options ``names`` (keys of :data:`SHARED_OPTIONS`) to ``parser``.

    ``defaults`` overrides a shared option's default for this sweep
    (``platform``'s choices are :data:`SWEEP_PLATFORMS`).
    """
    for name in names:
        flags, kw = SHARED_OPTIONS[name]
        kw = dict(kw)
        if name in defaults:
            kw["default"] = defaults.pop(name)
        parser.add_argument(*flags, **kw)
    if defaults:
        raise TypeError(f"defaults for options not added: {sorted(defaults)}")


def check_shared_options(args):
    """Refuse the options several sweeps share, before anything is drawn or compiled (SystemExit).

    Checks those ``args`` has: a sensor (``noise`` as a number, ``resolution``,
    ``saturation``), ``max_force``, ``rows``, ``points``, ``families``,
    ``train``, ``samples`` and ``order`` with ``generator``.  A negative noise
    std or force range would otherwise run to a plausible table, or fail deep
    in the learning phase with a message about curves.
    """

    def has(name):
        return isinstance(getattr(args, name, None), (int, float))

    if has("train") and args.train < 2:
        raise SystemExit(
            f"error: --train must be >= 2 (U is a gap between curves), got {args.train}"
        )
    if has("samples") and args.samples < 2:
        raise SystemExit(f"error: --samples must be >= 2, got {args.samples}")
    if has("order") and getattr(args, "generator", "paper") == "monotone" and args.order != 2:
        raise SystemExit(
            f"error: --order {args.order} sets Eq. 5's polynomial, which only --generator paper "
            "uses: add --generator paper, or leave --order at 2"
        )
    if isinstance(getattr(args, "targets", None), str):
        t = parse_floats(args.targets)
        if len(t) != 2 or not 0 < t[0] < t[1] <= 1:
            raise SystemExit("error: --targets must be lo,hi with 0 < lo < hi <= 1")
    if has("order") and has("samples") and not 1 <= args.order <= args.samples:
        raise SystemExit(
            f"error: --order {args.order} must be between 1 and --samples {args.samples}"
        )

    for name, flag in (("noise", "--noise"), ("resolution", "--resolution")):
        if has(name) and not (np.isfinite(getattr(args, name)) and getattr(args, name) >= 0):
            raise SystemExit(
                f"error: {flag} must be a finite sensor {name} >= 0 [N], got {getattr(args, name)}"
            )
    if has("saturation") and not args.saturation > 0:
        raise SystemExit(
            f"error: --saturation must be a force > 0 [N] (inf: none), got {args.saturation}"
        )
    if has("max_force") and not (np.isfinite(args.max_force) and args.max_force > 0):
        raise SystemExit(
            "error: --max-force must be a finite force > 0 [N] (the learned range), got "
            f"{args.max_force}"
        )
    for name in ("rows", "points"):
        if has(name) and getattr(args, name) < 2:
            raise SystemExit(f"error: --{name} must be >= 2, got {getattr(args, name)}")
    if isinstance(getattr(args, "families", None), str):
        check_families(args.families.split(","), getattr(args, "platform", None), "--families")


def _physics_families() -> tuple[str, ...]:
    try:
        from sims.physical import FAMILIES
    except ImportError:
        return ()
    return FAMILIES


def __getattr__(name: str):
    """``PHYSICS_FAMILIES``: :data:`sims.physical.FAMILIES` (pin beds pressed in MJX), imported
    when first read, so a law sweep never imports ``sims``; ``()`` where ``sims`` cannot be
    imported."""
    if name == "PHYSICS_FAMILIES":
        return _physics_families()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def check_families(families, platform=None, flag="--families") -> str:
    """Refuse unknown or mixed family names (SystemExit); return their source.

    Law families (``stiffjax.laws.FAMILIES``) run on every platform; physics
    families (``PHYSICS_FAMILIES``, read only when a name is not a law family)
    only on an MJX platform, and the two sources cannot share a sweep
    (different models).  ``families`` is a sequence of names or the option's
    comma-separated text (``"foam"`` is one name, not four letters).

    Returns:
      ``"law"`` or ``"physics"``.
    """
    from stiffjax.laws import FAMILIES

    if isinstance(families, str):  # the option's text, not a sequence of its letters
        families = families.split(",")
    fams = [f.strip() for f in families if f.strip()]
    if fams and all(f in FAMILIES for f in fams):
        return "law"
    physics = _physics_families()
    bad = [f for f in fams if f not in FAMILIES + physics]
    if bad or not fams:
        where = (
            f"physics families {', '.join(physics)}"
            if physics
            else "physics families (the sims package, which cannot be imported here)"
        )
        raise SystemExit(
            f"error: {flag}: unknown families {bad or fams!r}; choose law families "
            f"{', '.join(FAMILIES)} or {where}"
        )
    if any(f in FAMILIES for f in fams):
        raise SystemExit(
            f"error: {flag}: {','.join(fams)} mixes law and physics families; run each source "
            "in its own sweep"
        )
    if platform == "analytic":
        raise SystemExit(
            f"error: {flag}: physics families ({', '.join(physics)}) are MuJoCo pin "
            "beds: pass --platform gripper or --platform finger"
        )
    return "physics"


def run_cli(run: Callable, args):
    """``run(args)`` as a command: a refusal ends it with one line on stderr and exit status 2.

    A refusal is a ``SystemExit("error: ...")`` (the sweeps' option checks,
    :func:`refuse`) or the library's ``StiffjaxInputError``, whose message says
    what to fix; either is shown as its one line instead of a traceback.  The
    ``SystemExit`` raised keeps the message (``str(e)``) with code 2.
    """
    from stiffjax.validate import StiffjaxInputError

    try:
        try:
            return run(args)
        except StiffjaxInputError as e:
            raise SystemExit(f"error: {e}") from None
    except SystemExit as e:
        if isinstance(e.code, str):
            print(e.code, file=sys.stderr)
            sys.stderr.flush()
            e.code = 2
        raise


def print_table(rows: list[dict], columns: list[str], title: str = ""):
    """A plain one-screen table (no dependency)."""
    widths = {c: max(len(c), *(len(str(_fmt(r.get(c)))) for r in rows)) for c in columns}
    if title:
        print(title)
    print("  ".join(c.rjust(widths[c]) for c in columns))
    for r in rows:
        print("  ".join(str(_fmt(r.get(c))).rjust(widths[c]) for c in columns))
