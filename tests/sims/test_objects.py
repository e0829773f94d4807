"""sims.objects: make_objects' draws (law and physics families) and what it refuses."""

import jax
import pytest

import sims
from sims import physical


def test_object_counts_and_family_strings_are_refused_not_misread():
    """A bare family string would be read letter by letter, a bool as the count 1."""
    key = jax.random.PRNGKey(0)
    with pytest.raises(ValueError, match=r"got the string 'foam' \(read as the names"):
        sims.make_objects(key, 3, "foam")
    with pytest.raises(ValueError, match="got the string"):
        physical.sample_beds(key, 3, "foam")
    with pytest.raises(ValueError, match="positive integer number of objects, got True"):
        sims.make_objects(key, True)
    assert sims.make_objects(key, 2, ("foam",)).family.tolist() == [3, 3]


def test_unknown_law_families_are_refused():
    with pytest.raises(ValueError, match="unknown object families"):
        sims.make_objects(jax.random.PRNGKey(0), 4, families=("rubber",))
