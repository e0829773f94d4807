"""The public API: every name in ``stiffjax.__all__`` (and ``sims.__all__``) imports and is
documented, ``__all__`` is sorted, and nothing public is left out of it."""

import inspect
import sys
import types

import pytest

import stiffjax as sj


def _undocumented(module):
    bad = []
    for name in module.__all__:
        obj = getattr(module, name)  # raises AttributeError if a name does not import
        if isinstance(obj, (types.FunctionType, type, types.ModuleType)) or callable(obj):
            if not (inspect.getdoc(obj) or "").strip():
                bad.append(name)
    return bad


def test_every_public_name_imports_and_is_documented():
    assert not _undocumented(sj)
    for name in sj.__all__:
        obj = getattr(sj, name)
        if isinstance(obj, types.ModuleType):
            assert obj.__name__.startswith("stiffjax."), name


def test_all_is_sorted_and_complete():
    assert list(sj.__all__) == sorted(sj.__all__), "keep stiffjax.__all__ sorted, one per line"
    assert len(set(sj.__all__)) == len(sj.__all__)
    public = {
        n
        for n, v in vars(sj).items()
        if not n.startswith("_")
        and n != "annotations"
        and not (
            isinstance(v, types.ModuleType)
            and n not in sj.__all__
            and v.__name__ == f"stiffjax.{n}"
        )
    }
    assert public <= set(sj.__all__), sorted(public - set(sj.__all__))


def test_status_is_one_vocabulary():
    """``Status`` bits only: one names table, one describer, no ``STATUS_<BIT>`` aliases."""
    from stiffjax import status

    assert set(status.STATUS_TEXT) == {b for b in sj.Status if b}
    assert sj.describe_status is status.describe_status
    assert sj.Status is status.Status
    assert sj.describe_status(0) == "ok"
    assert sj.describe_status(sj.Status.NONFINITE | sj.Status.CAPACITY_FULL) == (
        f"{status.STATUS_TEXT[sj.Status.NONFINITE]}, {status.STATUS_TEXT[sj.Status.CAPACITY_FULL]}"
    )
    assert "unknown bits" in sj.describe_status(1 << 30)
    loaded = [m for n, m in sys.modules.items() if n == "stiffjax" or n.startswith("stiffjax.")]
    assert status in loaded and sj.types in loaded
    for mod in loaded:
        aliases = [n for n in vars(mod) if n.startswith("STATUS_") and n != "STATUS_TEXT"]
        assert not aliases, (mod.__name__, aliases)
    assert not hasattr(status, "status_names")


def test_sims_public_names_import_and_are_documented():
    sims = pytest.importorskip("sims")
    assert not _undocumented(sims)
    for name in sims.__all__:
        getattr(sims, name)
