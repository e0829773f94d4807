"""Learning presses on MuJoCo C in a worker process (:func:`start_learning_curves`).

A map's few training presses are latency-bound: eight held presses of ~11,500
steps each (a viscoelastic bed holds 0.2 s at each of ~35 stops) take ~6 s on
a GPU, whose step costs ~0.5 ms at any width, while MuJoCo C steps one bed in
~40 µs.  :func:`start_learning_curves` runs
``sims.learning_curves(..., engine="c")`` (:mod:`sims.cpress`: the same jobs,
each reading drawn from the object's key as MJX draws it) in a CPU-only child
process, started before the accelerator's work; the caller collects the
curves with :meth:`PendingCurves.result` when it needs them.  The child has
its own interpreter, so its NumPy bookkeeping never holds the caller's GIL.

The child imports ``sims`` with ``JAX_PLATFORMS=cpu``, loads the platform by
name, grid and ``overrides`` without MJX (:func:`sims.platforms.load_for_c`:
it steps MuJoCo C only), and reports its constants; :meth:`PendingCurves.result`
refuses curves pressed on a platform whose constants differ from the caller's.
Inputs and outputs pass through files in a temporary folder, written
atomically.  Warnings the child raised (unfinished presses) are raised again
in the caller.  ``python -m sims.cworker FOLDER`` is the child's entry point.
"""

from __future__ import annotations

import builtins
import dataclasses
import io
import json
import os
import pathlib
import shutil
import subprocess
import sys
import tempfile
import time
import warnings

import jax
import numpy as np

from stiffjax.io import atomic_write_bytes

from .objects import fail
from .types import N_LEVELS

# Platform constants that do not change a MuJoCo C press (how MJX batches its programs).
_PROGRAM_ONLY = ("chunk", "batch", "narrow", "schedule", "impl")


def platform_constants(plat) -> dict:
    """The scalar and tuple constants of a :class:`sims.Platform` that a press depends on
    (JSON-ready): two platforms with the same constants press alike on MuJoCo C."""
    out = {}
    for f in dataclasses.fields(plat):
        v = getattr(plat, f.name)
        if f.name in _PROGRAM_ONLY or not isinstance(v, (int, float, str, bool, tuple)):
            continue
        out[f.name] = list(v) if isinstance(v, tuple) else v
    return out


class PendingCurves:
    """The learning curves a worker process is pressing (:func:`start_learning_curves`)."""

    def __init__(self, proc: subprocess.Popen, folder: pathlib.Path, started: float):
        self.proc, self.folder, self.started = proc, folder, started
        self.collected = False
        # once collected: seconds from the start to the worker's imports, platform, presses
        # and end (its clock), and how long result() waited for it
        self.timing: dict = {}

    def result(self, plat=None, timeout: float | None = None):
        """``(curves_dF, curves_dtheta)`` as :func:`sims.learning_curves` returns them, once
        the worker is done (its warnings raised again here).

        Args:
          plat: the caller's platform: the curves are refused (``ValueError``) if the
            worker's platform constants differ from its.
          timeout: seconds to wait (``None``: as long as it takes).

        Raises:
          RuntimeError: the worker failed (its error output is quoted).
        """
        t0 = time.time()
        try:
            self.proc.wait(timeout=timeout)
            out = self.folder / "out.npz"
            if self.proc.returncode != 0 or not out.exists():
                err = self.folder / "stderr.txt"
                text = err.read_text(errors="replace") if err.exists() else ""
                tail = text.strip().splitlines()[-20:]
                raise RuntimeError(
                    f"the MuJoCo C learning-press worker failed (exit {self.proc.returncode}):\n"
                    + "\n".join(tail)
                )
            meta = json.loads((self.folder / "out.json").read_text())
            self.timing = {
                **{k: round(v - self.started, 3) for k, v in meta["at"].items()},
                "waited_s": round(time.time() - t0, 3),
            }
            with np.load(out) as z:
                dF, dth = z["dF"], z["dtheta"]
        finally:
            if self.proc.returncode is not None:
                self.collected = True
                shutil.rmtree(self.folder, ignore_errors=True)
        if plat is not None:
            mine = json.loads(json.dumps(platform_constants(plat)))
            diff = sorted(k for k in set(mine) | set(meta["constants"])
                          if mine.get(k) != meta["constants"].get(k))  # fmt: skip
            if diff:
                fail(
                    f"the worker pressed on a platform unlike the caller's (constants {diff}): "
                    "pass the caller's platform overrides to start_learning_curves."
                )
        for text, category in meta["warnings"]:
            kind = getattr(builtins, category, None)
            is_warning = isinstance(kind, type) and issubclass(kind, Warning)
            warnings.warn(text, kind if is_warning else UserWarning, stacklevel=2)
        return dF, dth

    def cancel(self):
        """Stop the worker (its curves are not needed) and remove its folder; a no-op once
        :meth:`result` has collected them."""
        if self.collected:
            return
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait()
        self.collected = True
        shutil.rmtree(self.folder, ignore_errors=True)


def start_learning_curves(
    name: str,
    objs,
    max_force: float,
    points: int,
    *,
    sensor,
    key,
    sensing: str = "moving",
    grid=(5, 5),
    overrides: dict | None = None,
    nthread: int = 0,
) -> PendingCurves:
    """Start ``sims.learning_curves(sims.load(name, "physics", grid, **overrides), objs,
    max_force, points, sensor=sensor, key=key, sensing=sensing, engine="c",
    nthread=nthread)`` in a worker process; returns at once.

    Args:
      name, grid, overrides: the platform (physics objects; ``overrides`` as
        :func:`sims.load` takes them).
      objs: ``[n]`` :class:`sims.PhysicsObjects` (host arrays).
      key: one raw ``jax.random`` key (``[2]`` uint32) or one per object (``[n, 2]``).
      sensor: the :class:`stiffjax.SensorModel` the presses read through.
      nthread: MuJoCo C threads (0: one per object, at most every CPU).
    """
    from .physical import check_grid
    from .platforms import PLATFORMS
    from .types import PhysicsObjects

    if name not in PLATFORMS:
        fail(f"unknown platform {name!r}: choose one of {PLATFORMS}.")
    grid = check_grid(grid)
    if sensing not in ("moving", "held"):
        fail(f"sensing must be 'moving' or 'held', got {sensing!r}.")
    if not isinstance(objs, PhysicsObjects):
        fail(f"start_learning_curves presses pin beds (sims.PhysicsObjects), got {type(objs)}.")
    typed = jax.dtypes.issubdtype(getattr(key, "dtype", np.uint32), jax.dtypes.prng_key)
    key = None if typed else np.asarray(key)
    if key is None or key.dtype != np.uint32 or key.shape[-1:] != (2,):
        got = "a typed key" if key is None else f"{key.dtype} {key.shape}"
        fail(f"key must be a raw jax.random key (uint32 [2] or [n, 2]), got {got}: pass "
             "jax.random.key_data(key) for a typed one.")  # fmt: skip
    if not (np.isfinite(max_force) and max_force > 0):
        fail(f"max_force must be a finite force > 0 [N], got {max_force!r}.")
    if not isinstance(points, (int, np.integer)) or not 2 <= points <= N_LEVELS:
        fail(f"points must be an integer in [2, {N_LEVELS}], got {points!r}.")
    folder = pathlib.Path(tempfile.mkdtemp(prefix="stiffjax-cworker-"))
    try:
        return _spawn(folder, name, grid, objs, max_force, points, sensor, key, sensing,
                      overrides, nthread)  # fmt: skip
    except BaseException:
        shutil.rmtree(folder, ignore_errors=True)
        raise


def _spawn(folder, name, grid, objs, max_force, points, sensor, key, sensing, overrides, nthread):
    n = int(np.shape(objs.family)[0])
    spec = {
        "name": name,
        "grid": list(grid),
        "overrides": dict(overrides or {}),
        "max_force": float(max_force),
        "points": int(points),
        "sensor": [float(sensor.noise_std), float(sensor.resolution), float(sensor.saturation)],
        "sensing": sensing,
        "nthread": int(nthread) or min(n, os.cpu_count() or 1),
    }
    arrays = {f"objs_{f}": np.asarray(v) for f, v in zip(objs._fields, objs)}
    np.savez(folder / "in.npz", key=key, **arrays)
    (folder / "in.json").write_text(json.dumps(spec))
    # (the folder holding this sims package first: the child imports the caller's code)
    here = str(pathlib.Path(__file__).resolve().parent.parent)
    path = os.pathsep.join([here, *filter(None, [os.environ.get("PYTHONPATH")])])
    env = {**os.environ, "JAX_PLATFORMS": "cpu", "PYTHONPATH": path}
    started = time.time()
    with open(folder / "stderr.txt", "wb") as err:  # (a file: a chatty child never blocks)
        proc = subprocess.Popen(
            # -P: the working directory stays off sys.path (another checkout there would
            # shadow the caller's sims)
            [sys.executable, "-P", "-m", "sims.cworker", str(folder)],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=err,
        )
    return PendingCurves(proc, folder, started)


def main(argv=None) -> int:
    """The worker: press the curves its folder asks for, write them there."""
    at = {"python": time.time()}
    folder = pathlib.Path((argv or sys.argv[1:])[0])
    spec = json.loads((folder / "in.json").read_text())
    import sims
    from stiffjax.sensor import SensorModel

    from .platforms import load_for_c

    at["imported"] = time.time()
    plat = load_for_c(spec["name"], grid=tuple(spec["grid"]), **spec["overrides"])
    at["platform"] = time.time()
    with np.load(folder / "in.npz") as z:
        objs = sims.PhysicsObjects(*(z[f"objs_{f}"] for f in sims.PhysicsObjects._fields))
        key = z["key"]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        dF, dth = sims.learning_curves(
            plat, objs, spec["max_force"], spec["points"], sensor=SensorModel(*spec["sensor"]),
            key=key, sensing=spec["sensing"], engine="c", nthread=spec["nthread"],
        )  # fmt: skip
    at["pressed"] = time.time()
    meta = {
        "constants": platform_constants(plat),
        "warnings": [[str(w.message), w.category.__name__] for w in caught],
        "at": at,
    }
    atomic_write_bytes(folder / "out.json", json.dumps(meta).encode())
    buf = io.BytesIO()
    np.savez(buf, dF=dF, dtheta=dth)
    atomic_write_bytes(folder / "out.npz", buf.getvalue())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
