"""sims.trace_cache: a stored trace replaces tracing in a later process, and never serves a stale
program."""

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import pytest

pytest.importorskip("mujoco")
pytest.importorskip("flatbuffers")
from sims import trace_cache  # noqa: E402


class In(NamedTuple):
    x: jax.Array
    k: jax.Array


class Out(NamedTuple):
    y: jax.Array
    n: jax.Array


def make(counter):
    def f(a: In, scale):
        counter.append(1)  # runs once per trace
        return Out(y=jnp.sin(a.x) * scale + a.k.astype(jnp.float32).sum(), n=jnp.sum(a.k))

    return jax.jit(f)


@pytest.fixture
def folder(tmp_path, monkeypatch):
    monkeypatch.setattr(trace_cache, "_folder", lambda: tmp_path)
    return tmp_path


def args(n=5):
    return In(
        x=np.linspace(0.0, 1.0, n, dtype=np.float32), k=np.arange(n, dtype=np.uint32)
    ), jnp.float32(2.0)


def test_second_process_loads_instead_of_tracing(folder):
    traces = []
    a = trace_cache.TracedProgram(make(traces), Out, key=("k", 1))(*args())
    assert len(traces) == 1 and len(list(folder.glob("*.jaxexport"))) == 1
    fresh = []  # a new program object: what a new process builds
    b = trace_cache.TracedProgram(make(fresh), Out, key=("k", 1))(*args())
    assert fresh == []  # the stored trace was used
    ref = make([])(*args())
    for u, v, w in zip(a, b, ref):
        np.testing.assert_array_equal(np.asarray(u), np.asarray(w))
        np.testing.assert_array_equal(np.asarray(v), np.asarray(w))
    assert isinstance(b, Out)


def test_other_shapes_or_keys_get_their_own_entry(folder):
    traces = []
    trace_cache.TracedProgram(make(traces), Out, key=("k", 1))(*args(5))
    trace_cache.TracedProgram(make(traces), Out, key=("k", 1))(
        *args(7)
    )  # new shape: traced, stored
    trace_cache.TracedProgram(make(traces), Out, key=("k", 2))(
        *args(5)
    )  # new static key: traced, stored
    assert len(traces) == 3 and len(list(folder.glob("*.jaxexport"))) == 3


def test_a_bad_entry_falls_back_to_tracing_with_a_warning(folder):
    trace_cache.TracedProgram(make([]), Out, key=("k", 3))(*args())
    (path,) = folder.glob("*.jaxexport")
    path.write_bytes(b"not an export")
    traces = []
    with pytest.warns(UserWarning, match="not exported"):
        out = trace_cache.TracedProgram(make(traces), Out, key=("k", 3))(*args())
    assert traces == [1]
    np.testing.assert_array_equal(np.asarray(out.y), np.asarray(make([])(*args()).y))


def test_off_without_a_compile_cache_or_when_disabled(monkeypatch, tmp_path):
    before = jax.config.jax_compilation_cache_dir
    try:  # only the setting is read here: nothing compiles while it points at tmp_path
        jax.config.update("jax_compilation_cache_dir", None)
        assert trace_cache._folder() is None
        jax.config.update("jax_compilation_cache_dir", str(tmp_path))
        assert trace_cache._folder() == tmp_path / "stiffjax-traced"
        monkeypatch.setenv("STIFFJAX_TRACE_CACHE", "0")
        assert trace_cache._folder() is None
    finally:
        jax.config.update("jax_compilation_cache_dir", before)


def test_platform_key_sees_constants_not_the_model():
    import sims

    g = sims.load("gripper")
    key = dict(trace_cache.platform_key(g))
    assert key["name"] == "'gripper'" and "model" not in key
    assert trace_cache.platform_key(
        sims.load("gripper", press_speed=50.0)
    ) != trace_cache.platform_key(g)


@pytest.fixture
def compiles():
    """Names of the backend compiles while the test runs (the listener is removed after it)."""
    seen = []

    def listen(name, secs, **kw):
        if name == "/jax/core/compile/backend_compile_duration":
            seen.append(name)

    jax.monitoring.register_event_duration_secs_listener(listen)
    yield seen
    jax.monitoring.unregister_event_duration_listener(listen)


@pytest.mark.parametrize("stored", [True, False])
def test_precompile_then_call_traces_and_compiles_once(stored, tmp_path, monkeypatch, compiles):
    monkeypatch.setattr(trace_cache, "_folder", lambda: tmp_path if stored else None)
    traces = []
    prog = trace_cache.TracedProgram(make(traces), Out, key=("k", 4, stored))
    specs = jax.tree_util.tree_map(lambda x: jax.ShapeDtypeStruct(np.shape(x), x.dtype), args(6))
    fut = prog.precompile(*specs)
    assert prog.precompile(*specs) is fut  # one job per signature
    fut.result()
    assert traces == [1]
    before = len(compiles)
    out = prog(*args(6))
    assert traces == [1] and len(compiles) == before  # the call found it compiled
    np.testing.assert_array_equal(np.asarray(out.y), np.asarray(make([])(*args(6)).y))
    prog(*args(3))  # other shapes: compiled as usual
    assert traces == [1, 1] and len(compiles) > before  # (the listener does see compiles)
