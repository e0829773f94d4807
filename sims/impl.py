"""Which MJX implementation steps the physics objects: ``"jax"`` (the default) or ``"warp"``.

MJX steps a model either in JAX (``impl="jax"``, the default: XLA kernels, any device) or in
NVIDIA Warp (``impl="warp"``, MuJoCo Warp's CUDA kernels behind JAX's FFI; Warp's CPU
device runs the same kernels for development).  ``sims.load(name, objects="physics",
impl="warp")`` gives a platform whose press program steps Warp; nothing else changes: the
same controller, the same recorder, the same budget checks.  Results agree with
``impl="jax"`` to float32 noise (both float32; ``tests/sims/test_impl.py`` checks the press
program's results against the JAX one, ``benchmarks/warp_probe.py`` the raw step).

What Warp needs that JAX does not, all here:

* **Data of a whole batch.**  A Warp ``Data`` keeps its contacts in arrays shared by all of
  a batch's worlds (``naconmax`` counts every world) and only the rest per world; under
  ``vmap`` the shared arrays stay unbatched.  :func:`make_data` sizes them for ``worlds``
  worlds from the scene's explicit contact pairs (every geom of the pin-bed scenes has
  ``contype = conaffinity = 0``, so a world has at most ``npair`` contacts: no overflow).
  The shared arrays are scratch that each step's collision rebuilds, so a loop that carries
  state from step block to step block carries only the per-world leaves
  (:func:`state_split`) and takes the shared ones from a template each block.
* **A per-object broadphase box.**  Warp's broadphase reads ``geom_aabb``; the pad's radius
  differs per object, so the pad's box is set from it (:func:`pad_aabb`, used by
  :func:`sims.scene.object_model`).  Without it a pad larger than the model file's loses
  contacts (gripper load 6.67 N against 3.84 N, measured).
* **A loop outside the vmap.**  A ``lax.while_loop`` with a per-object predicate inside
  ``vmap`` batches every carry leaf, the shared arrays too, which Warp's batching rule
  refuses; the slot pool (:mod:`sims.pool`) loops outside the vmap, so ``impl="warp"`` runs
  the pool schedule only.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

IMPLS = ("jax", "warp")


def check(impl: str) -> str:
    if impl not in IMPLS:
        raise ValueError(f"impl must be one of {IMPLS}, got {impl!r}.")
    return impl


def put_model(mjx, mj, impl: str = "jax"):
    """``mjx.put_model(mj)`` for ``impl``; Warp's in-kernel overflow printf switched off (the
    scenes cannot overflow: :func:`make_data`)."""
    if check(impl) == "jax":
        return mjx.put_model(mj)
    try:
        import warp
    except ImportError as e:
        raise ValueError(
            "impl='warp' needs NVIDIA Warp: pip install warp-lang (MuJoCo Warp runs on its "
            f"CUDA and CPU devices); import failed: {e}"
        ) from None
    # no line per kernel module loaded (hundreds, on every start)
    if hasattr(warp, "LOG_WARNING"):
        warp.config.log_level = warp.LOG_WARNING
    else:
        warp.config.quiet = True
    m = mjx.put_model(mj, impl="warp")
    return m.replace(opt=m.opt.replace(_impl=m.opt._impl.replace(warn_overflow=0)))


def contacts_per_world(mj) -> int:
    """The most contacts one world can have: its explicit pairs (the scenes collide no geom
    pair by contype / conaffinity)."""
    if np.any(np.asarray(mj.geom_contype)) or np.any(np.asarray(mj.geom_conaffinity)):
        raise ValueError(
            "impl='warp' sizes contacts from the scene's explicit pairs; this model also "
            "collides geoms by contype/conaffinity."
        )
    return int(mj.npair)


def make_data(mjx, mj, worlds: int):
    """A Warp ``Data`` for a batch of ``worlds`` worlds (its shared contact arrays sized for
    all of them; elliptic condim-3 contacts take 3 constraint rows each, with room for 2x)."""
    nc = contacts_per_world(mj)
    return mjx.make_data(mj, impl="warp", naconmax=max(1, worlds) * nc, njmax=6 * nc + 8)


def shared_mask(d) -> list[bool]:
    """Per leaf of ``d``: whether a Warp Data shares it by all worlds (contacts and their
    counters: unbatched under ``vmap``).  All False for a JAX Data."""
    leaves = jax.tree_util.tree_leaves(d)
    impl = getattr(getattr(d, "impl", None), "value", "jax")
    if impl != "warp":
        return [False] * len(leaves)
    from mujoco.mjx._src.types import tree_path_to_attr_str
    from mujoco.mjx.warp import types as mjxw_types

    batched = mjxw_types._BATCH_DIM["Data"]  # noqa: SLF001 (MJX-Warp's own table)
    paths = jax.tree_util.tree_flatten_with_path(d)[0]
    return [not batched.get(tree_path_to_attr_str(p), True) for p, _ in paths]


def state_split(template):
    """``(split, join)`` for a loop that carries Data of a batch from block to block.

    ``split(d)``: the list of ``d``'s per-world leaves; ``join(own)``: a Data of those leaves
    and ``template``'s shared ones (Warp's contact scratch, rebuilt by every step).  For a
    JAX Data every leaf is per world: ``join(split(d))`` is ``d``.  A shared leaf whose
    elements are all one value (all of Warp's, at ~3.9 kB a world) is made inside the
    program (``jnp.full``) rather than captured: a captured array is a constant of the
    compiled program, 16 MB of them at 4,096 worlds, compiled, hashed and cached with it.
    """
    leaves, tree = jax.tree_util.tree_flatten(template)
    shared = shared_mask(template)
    made = [_uniform(x) if sh else None for x, sh in zip(leaves, shared)]

    def split(d):
        return [x for x, sh in zip(jax.tree_util.tree_leaves(d), shared) if not sh]

    def join(own):
        it = iter(own)
        out = []
        for x, sh, fill in zip(leaves, shared, made):
            if not sh:
                out.append(next(it))
            else:
                out.append(x if fill is None else jnp.full(x.shape, fill, x.dtype))
        return jax.tree_util.tree_unflatten(tree, out)

    return split, join


def _uniform(x):
    """The one value of a concrete array's elements (0 for an empty one), else ``None``."""
    if isinstance(x, jax.core.Tracer):
        return None
    a = np.asarray(x)
    if a.size == 0:
        return a.dtype.type(0)
    first = a.reshape(-1)[0]
    return first if np.all(a == first) else None


def pad_aabb(base_aabb, pad_geom: int, radius):
    """``geom_aabb`` with the pad's box that of a sphere of ``radius`` (centre 0, half-size r)."""
    row = jnp.stack([jnp.zeros(3, base_aabb.dtype), jnp.full((3,), radius, base_aabb.dtype)])
    return base_aabb.at[pad_geom].set(row.reshape(base_aabb[pad_geom].shape))
