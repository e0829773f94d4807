"""The closed loop's options (stiffjax.grasp_options): one pytree, static shape fields, traced
values, replaced by field name."""

import jax
import pytest

from stiffjax.grasp_options import GraspOptions, grasp_options


def test_options_are_one_pytree_of_static_shapes_and_traced_values():
    o = GraspOptions()
    leaves, tree = jax.tree_util.tree_flatten(o)
    # span, umbral, go_A, load, load_onset, the sensor's 3 fields, settle_tol
    assert len(leaves) == 9 and jax.tree_util.tree_unflatten(tree, leaves) == o
    assert hash(GraspOptions(n_samples=4)) != hash(o)  # static fields key the program
    assert grasp_options(None, umbral=3.0) == GraspOptions(umbral=3.0)
    assert grasp_options(o) is o
    with pytest.raises(TypeError, match="umbrl"):
        grasp_options(o, umbrl=3.0)
    with pytest.raises(TypeError, match="GraspOptions"):
        grasp_options({"umbral": 3.0})
