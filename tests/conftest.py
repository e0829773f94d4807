"""Shared test settings: the hypothesis profiles, a fresh JAX compilation cache, the xdist groups.

Hypothesis: ``ci`` (the default) draws a fixed, derandomized set of examples, so every run of the
suite checks the same cases in the same time; ``HYPOTHESIS_PROFILE=dev`` searches wider and longer.

JAX's persistent compilation cache is on from the start of the session, in a fresh folder of
each test process (``STIFFJAX_TEST_JAX_CACHE=DIR`` keeps it in ``DIR`` instead, across runs):
every test runs the programs as a sweep does (a sweep's ``main`` turns the cache on, and with it
the stored traces of :mod:`sims.trace_cache`), whichever test ran first; two platforms or jitted
functions that build the same program compile it once; a run never reads or fills the user's
``~/.cache/stiffjax-jax``, so it takes as long on every machine and every time (cold).  The
sweeps a test starts in a subprocess inherit the folder (``STIFFJAX_JAX_CACHE``).

xdist (``-n 2`` in the pytest options): a module's tests stay on one worker, so its
module-scoped fixtures are built once; the modules listed in :data:`GROUPS` share one worker
too, because they run the same compiled programs (the MJX press of a platform at one call
shape), and so do the modules of tests/cli/ (its package-scoped fixtures).  A test marked with
an xdist group keeps it: tests/sims/conftest.py marks every test that runs one of its fixtures'
compiled programs with that program's group, whichever module it is in.  The groups go out
longest first (:data:`LONGEST_FIRST`).
"""

import os
import shutil
import tempfile

import pytest
from hypothesis import HealthCheck, settings

settings.register_profile(
    "ci",
    max_examples=25,
    derandomize=True,
    database=None,
    deadline=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
settings.register_profile(
    "dev",
    max_examples=400,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


def _compilation_cache():
    """Turn on JAX's persistent compilation cache in this process's own folder."""
    from sweeps import common

    worker = os.environ.get("PYTEST_XDIST_WORKER", "main")
    keep = os.environ.get("STIFFJAX_TEST_JAX_CACHE")
    if keep:
        path = os.path.join(keep, worker)  # one folder per worker: writes are not atomic
        os.makedirs(path, exist_ok=True)
    else:
        path = tempfile.mkdtemp(prefix=f"stiffjax-test-jax-{worker}-")
    os.environ["STIFFJAX_JAX_CACHE"] = path  # what a sweep's main (and a subprocess) uses
    common.enable_compilation_cache(path)
    return None if keep else path


def pytest_configure(config):
    config._stiffjax_jax_cache = _compilation_cache()


def pytest_unconfigure(config):
    path = getattr(config, "_stiffjax_jax_cache", None)
    if path:
        shutil.rmtree(path, ignore_errors=True)


# Modules that run the same compiled programs: each group runs on one xdist worker.
GROUPS = {
    # the law objects' MJX gripper at 6 objects a call (tests/sims/conftest.py's `gripper`)
    "law_gripper": (os.path.join("sweeps", "test_umbral_mjx.py"),),
    # the one-device reference sweep (tests/sweeps/conftest.py) of the multi-device sweeps
    "multi_device": (
        os.path.join("sweeps", "test_sharding.py"),
        os.path.join("sweeps", "test_launch.py"),
    ),
    # the host estimator's numba build (seconds, once per process) and the XLA estimates
    "realtime": ("test_host_estimator.py", "test_realtime.py"),
    # the tuning study's jitted helpers at the shapes of its --quick run
    "tune": ("test_tune.py", os.path.join("sweeps", "test_tuning_study.py")),
    # the small baselines study's programs (tests/sweeps/conftest.py BASELINE_STUDY)
    "baseline": (
        os.path.join("sweeps", "test_baseline_study.py"),
        os.path.join("sweeps", "test_baseline_rates.py"),
    ),
    # the position-control streams of tests/training.py and their per_object scan
    "stream": ("test_stream.py", os.path.join("sweeps", "test_stream_sweep.py")),
}


# The groups that take longest cold (``--durations``), longest first; the rest follow in
# collection order.  xdist (``--no-loadscope-reorder`` in the pytest options) hands out the
# groups in the order of the collection, the next one to whichever worker is free: the long
# groups start at once on the two workers and the short ones fill in at the end, so neither
# worker is left alone with a long group at the end (longest-first scheduling).
LONGEST_FIRST = (
    "physics",
    "cli",
    "multi_device",
    "test_fused.py",
    "stream",
    "test_estimator.py",
    "law_finger",
    "physics_gripper",
    "law_gripper",
    "test_pipeline.py",
    "tune",
    "test_estimator_properties.py",
    "baseline",
    "realtime",
    os.path.join("sweeps", "test_umbral.py"),
    os.path.join("sweeps", "test_figures.py"),
    "test_baselines.py",
    os.path.join("sweeps", "test_common.py"),
    os.path.join("sweeps", "test_consistency.py"),
)


# The minutes-long part of the suite (``slow``: ``make test-slow``, CI's second job): the pin-bed
# programs (tests/sims' ``physics`` and ``physics_gripper`` groups: MJX against MuJoCo C, the
# settled truth, the physics grasps), the multi-device and multi-process sweeps, the tuning and
# baselines studies, the whole-script runs, the closed loops and the fused kernel in Pallas'
# interpreter below; the cold ``--durations`` of the suite put them at over half of its worker
# time.
SLOW_GROUPS = ("physics", "physics_gripper", "multi_device", "tune", "baseline")
SLOW_MODULES = tuple(
    os.path.join(*p.split("/"))
    for p in (
        "sweeps/test_umbral_physics.py",
        "sweeps/test_figures.py",
        "sweeps/test_grasp_study.py",
        "sweeps/test_umbral_mjx.py",
        "cli/test_uncertainty.py",
        "cli/test_docs.py",
        "test_fused.py",
        "test_pipeline.py",
        "sims/test_force_channel.py",
        "sims/test_impl.py",
        "sims/test_grasp.py",
        "sims/test_vam_learning.py",
        "sweeps/test_stream_sweep.py",
    )
)


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    """Mark every test with its xdist group: its own mark, GROUPS, tests/cli/ as one (its
    package-scoped fixtures), else its module; order the tests by LONGEST_FIRST (a group's tests
    stay in their order, together)."""
    group_of = {name: g for g, names in GROUPS.items() for name in names}
    here = os.path.dirname(os.path.abspath(__file__))
    groups = []
    for item in items:
        mark = item.get_closest_marker("xdist_group")
        if mark is not None:  # marked by its module or by tests/sims/conftest.py
            group = mark.args[0]
        else:
            rel = os.path.relpath(str(item.path), here)
            group = group_of.get(rel, "cli" if rel.startswith("cli" + os.sep) else rel)
            item.add_marker(pytest.mark.xdist_group(group))
        groups.append(group)
        rel = os.path.relpath(str(item.path), here)
        if group in SLOW_GROUPS or rel in SLOW_MODULES:
            item.add_marker(pytest.mark.slow)
    rank = {g: i for i, g in enumerate(LONGEST_FIRST)}
    first = {}
    for i, g in enumerate(groups):
        first.setdefault(g, len(LONGEST_FIRST) + i)
    order = sorted(range(len(items)), key=lambda i: (rank.get(groups[i], first[groups[i]]), i))
    items[:] = [items[i] for i in order]
