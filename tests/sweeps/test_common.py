"""sweeps.common: the simulation chunk an MJX sweep takes when --chunk is 0, the run folder, the
family checks and the error percentile."""

import jax

from sweeps import common, sharding, umbral


class FakeGPU:
    platform = "gpu"
    device_kind = "Fake H100"

    def __init__(self, free):
        self.free = free

    def memory_stats(self):
        return {"bytes_limit": 80 * 2**30, "bytes_in_use": 80 * 2**30 - self.free}


def test_cpu_keeps_small_chunks():
    assert common.choose_chunk(128, 65536)[0] == common.CPU_CHUNK
    assert common.choose_chunk(128, 100)[0] == 100


def test_accelerator_takes_whole_calls_up_to_every_object(monkeypatch):
    monkeypatch.setattr(jax, "devices", lambda: [FakeGPU(60 * 2**30)])
    assert common.choose_chunk(16384, 65536)[0] == 65536  # all in one chunk (4 calls)
    assert common.choose_chunk(16384, 1000)[0] == 1000  # fewer than one call: all of them
    # little free memory: whole calls that fit, at least one call
    small = 16384 * 3 * common.CHUNK_BYTES_PER_OBJECT * 4 + 1
    monkeypatch.setattr(jax, "devices", lambda: [FakeGPU(small)])
    assert common.choose_chunk(16384, 10**6)[0] == 3 * 16384
    monkeypatch.setattr(jax, "devices", lambda: [FakeGPU(1)])
    assert common.choose_chunk(16384, 10**6)[0] == 16384


def test_a_resumed_folder_keeps_its_chunk(tmp_path, monkeypatch):
    opts = {"objects": 65536, "chunk": 0}
    folder = common.RunFolder(str(tmp_path), opts)
    folder.record(chunk_chosen=32768, chunk_why="test")
    prev = common.recorded(str(tmp_path), opts, "chunk_chosen")
    monkeypatch.setattr(jax, "devices", lambda: [FakeGPU(60 * 2**30)])
    assert common.choose_chunk(16384, 65536, prev)[0] == 32768
    assert common.recorded(str(tmp_path), {**opts, "objects": 4096}, "chunk_chosen") is None
    assert common.recorded(str(tmp_path / "none"), opts, "chunk_chosen") is None


# ------------------------------------------------------------ the run folder: claims, --fresh
import json  # noqa: E402
import os  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

# Two of these run at once, ROUNDS rounds each: in round r both meet at a barrier (a file
# each), then open the same new folder, with other options (r < DIFFERENT) or the same ones,
# and a winner writes UNITS tiny units (its seed and its id) and a CSV.  One line per round:
# "r claimed" or "r refused".
CLAIM_WORKER = r"""
import os, sys, time
import numpy as np
from sweeps import common
base, me, rounds, different, units = sys.argv[1], int(sys.argv[2]), *map(int, sys.argv[3:6])
for r in range(rounds):
    open(os.path.join(base, f"ready-{r}-{me}"), "w").close()
    while not os.path.exists(os.path.join(base, f"ready-{r}-{1 - me}")):
        pass  # (a spin: both leave within microseconds of each other)
    seed = me if r < different else 7
    try:
        folder = common.RunFolder(os.path.join(base, str(r)), {"seed": seed, "objects": 4})
    except SystemExit as e:
        print(r, "refused", str(e).replace(chr(10), " "), flush=True)
        continue
    for u in range(units):
        folder.unit(f"u{u}", lambda: {"seed": np.int64(seed), "who": np.int64(me)})
        time.sleep(0.001)
    common.atomic_csv(folder.path("result.csv"), [{"seed": seed}], ["seed"])
    folder.close()
    print(r, "claimed", flush=True)
"""


def _env():
    return {**os.environ, "PYTHONPATH": ROOT + os.pathsep + os.environ.get("PYTHONPATH", "")}


def test_two_runs_started_together_never_mix(tmp_path):
    """Two processes open one new folder at once, 20 times with other options (exactly one is
    refused, every unit and the CSV are the winner's) and 5 times with the same (they share)."""
    rounds, different, units = 25, 20, 4
    args = [str(tmp_path), str(rounds), str(different), str(units)]
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", CLAIM_WORKER, args[0], str(me), *args[1:]],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=_env(),
            cwd=ROOT,
        )
        for me in (0, 1)
    ]
    outs = [p.communicate(timeout=120) for p in procs]
    assert all(p.returncode == 0 for p in procs), [o[1][-2000:] for o in outs]
    said = [dict(line.split(" ", 1) for line in o[0].splitlines()) for o in outs]
    refused = mixed = 0
    for r in range(rounds):
        verdicts = [s[str(r)].split()[0] for s in said]
        folder = tmp_path / str(r)
        seeds = {int(np.load(folder / "units" / f"u{u}.npz")["seed"]) for u in range(units)}
        cfg = json.loads((folder / "config.json").read_text())["options"]
        csv_seed = int((folder / "result.csv").read_text().split()[1])
        if r < different:
            assert sorted(verdicts) == ["claimed", "refused"], (r, said[0][str(r)], said[1][str(r)])
            loser = verdicts.index("refused")
            assert "other options (differs in: seed)" in said[loser][str(r)]
            winner = 1 - loser
            refused += 1
        else:
            assert verdicts == ["claimed", "claimed"], r
            winner = 7
        mixed += seeds != {winner} or cfg["seed"] != winner or csv_seed != winner
    assert (refused, mixed) == (different, 0)


SWEEP = ["--objects", "12", "--umbrals", "0,100", "--seeds", "1", "--no-plot", "--no-progress"]


def _sweep(out, *extra):
    return subprocess.Popen(
        [sys.executable, "-m", "sweeps.umbral", *SWEEP, "--out", str(out), *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=_env(),
        cwd=ROOT,
    )


def test_two_real_sweeps_with_other_seeds_into_one_folder(tmp_path):
    """The Fig. 6 sweep twice at once (two processes) into one new --out, --seed 0 and --seed 1:
    one runs, the other is refused with one line and exit status 2, and the CSV is a solo run's."""
    pair = [_sweep(tmp_path / "both", "--seed", str(s)) for s in (0, 1)]
    outs = [p.communicate(timeout=300) for p in pair]
    codes = [p.returncode for p in pair]
    assert sorted(codes) == [0, 2], [o[1][-2000:] for o in outs]
    loser = codes.index(2)
    assert outs[loser][1].strip().count("\n") == 0 and "other options" in outs[loser][1]
    winner = 1 - loser
    # the solo run in this process (the pair's programs are in the shared compilation cache)
    umbral.main([*SWEEP, "--out", str(tmp_path / "solo"), "--seed", str(winner)])
    assert (tmp_path / "both" / "umbral.csv").read_bytes() == (
        tmp_path / "solo" / "umbral.csv"
    ).read_bytes()
    assert sorted(os.listdir(tmp_path / "both" / "units")) == sorted(
        os.listdir(tmp_path / "solo" / "units")
    )


def _old_sweep(out):
    """A finished sweep folder of options {"seed": 1}: config, CSV, figure, timing, units."""
    folder = common.RunFolder(str(out), {"seed": 1})
    folder.unit("a", lambda: {"x": np.arange(3)})
    common.atomic_csv(folder.path("umbral.csv"), [{"seed": 1}], ["seed"])
    (out / "fig6.png").write_bytes(b"old figure")
    common.atomic_json(folder.path("timing.json"), {"s": 1})
    folder.close()


OLD = {"umbral.csv", "fig6.png", "timing.json"}


def test_fresh_removes_the_old_deliverables_first(tmp_path):
    _old_sweep(tmp_path)
    (tmp_path / "notes.md").write_text("mine")  # not a sweep's file: kept
    with pytest.raises(SystemExit, match="other options"):
        common.RunFolder(str(tmp_path), {"seed": 2})
    assert OLD <= set(os.listdir(tmp_path))  # refused: nothing removed
    folder = common.RunFolder(str(tmp_path), {"seed": 2}, fresh=True)
    # the new run is interrupted before it writes anything: no old result beside its config
    files = {p for p in os.listdir(tmp_path) if not p.startswith(".")}
    assert files == {"config.json", "units", "notes.md"} and not os.listdir(tmp_path / "units")
    assert json.loads((tmp_path / "config.json").read_text())["options"] == {"seed": 2}
    folder.close()


def test_an_interrupted_fresh_is_finished_by_the_next_run(tmp_path, monkeypatch):
    _old_sweep(tmp_path)
    unlink, calls = os.unlink, []

    def dies_on_the_third(p):
        calls.append(p)
        if len(calls) == 3:
            raise KeyboardInterrupt("killed while clearing")
        unlink(p)

    monkeypatch.setattr(common.os, "unlink", dies_on_the_third)
    with pytest.raises(KeyboardInterrupt):
        common.RunFolder(str(tmp_path), {"seed": 2}, fresh=True)
    monkeypatch.setattr(common.os, "unlink", unlink)
    left = set(os.listdir(tmp_path))
    assert "config.json" not in left and OLD & left  # old results, but no config to label them
    folder = common.RunFolder(str(tmp_path), {"seed": 2})  # (no --fresh: it finishes the clearing)
    assert not OLD & set(os.listdir(tmp_path)) and not os.listdir(tmp_path / "units")
    assert json.loads((tmp_path / "config.json").read_text())["options"] == {"seed": 2}
    assert not (tmp_path / common.CLEARING).exists()
    folder.close()


def test_same_options_share_and_fresh_refuses_to_clear_a_folder_in_use(tmp_path):
    busy = common.RunFolder(str(tmp_path), {"seed": 1})
    same = common.RunFolder(str(tmp_path), {"seed": 1})  # the same options share it
    with pytest.raises(SystemExit, match="another sweep is running in"):
        common.RunFolder(str(tmp_path), {"seed": 2}, fresh=True)
    assert json.loads((tmp_path / "config.json").read_text())["options"] == {"seed": 1}
    busy.close(), same.close()
    common.RunFolder(str(tmp_path), {"seed": 2}, fresh=True).close()


def _refusal(capsys, fn):
    """fn() run as a sweep's command: its one stderr line (exit status 2 checked)."""
    with pytest.raises(SystemExit) as e:
        common.run_cli(lambda _: fn(), None)
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: "), err
    return err


def test_damaged_config_is_named_and_fresh_clears_it(tmp_path, capsys):
    _old_sweep(tmp_path)
    (tmp_path / "config.json").write_text('{"options": {"seed": 1')  # cut short
    err = _refusal(capsys, lambda: common.RunFolder(str(tmp_path), {"seed": 1}))
    assert "config.json is damaged" in err and "--fresh" in err
    common.RunFolder(str(tmp_path), {"seed": 1}, fresh=True).close()
    assert not OLD & set(os.listdir(tmp_path))
    assert json.loads((tmp_path / "config.json").read_text())["options"] == {"seed": 1}


@pytest.mark.parametrize("damage", ["garbage", "cut"])
@pytest.mark.parametrize("kind", [common.RunFolder, sharding.ProcessFolder])
def test_damaged_unit_is_named(tmp_path, capsys, kind, damage):
    folder = kind(str(tmp_path), {"seed": 1})
    x = folder.unit("u0", lambda: {"x": np.arange(3)})["x"]
    np.testing.assert_array_equal(x, [0, 1, 2])
    unit = tmp_path / "units" / "u0.npz"
    whole = unit.read_bytes()
    unit.write_bytes(b"PK\x03\x04 not a zip" if damage == "garbage" else whole[: len(whole) // 2])
    err = _refusal(capsys, lambda: folder.unit("u0", lambda: {"x": np.arange(3)}))
    assert f"resume unit {unit} is damaged" in err and "delete it to recompute it" in err
    unit.unlink()  # as the message says: the unit is computed again
    assert folder.unit("u0", lambda: {"x": np.arange(4)})["x"].size == 4
    if kind is common.RunFolder:
        folder.close()
    else:
        folder.folder.close()


def test_out_that_is_a_file_or_cannot_be_written(tmp_path, capsys):
    (tmp_path / "f").write_text("x")
    err = _refusal(capsys, lambda: common.RunFolder(str(tmp_path / "f"), {}))
    assert "is a file, not a folder" in err
    err = _refusal(capsys, lambda: common.RunFolder(str(tmp_path / "f" / "sub"), {}))
    assert "cannot create --out" in err
    ro = tmp_path / "ro"
    ro.mkdir()
    if os.geteuid() == 0:  # (root writes through modes: make the folder immutable)
        if subprocess.run(["chattr", "+i", str(ro)], capture_output=True).returncode:
            pytest.skip("root without chattr: no read-only folder to test")
    else:
        ro.chmod(0o500)
    try:
        err = _refusal(capsys, lambda: common.RunFolder(str(ro), {}))
    finally:
        if os.geteuid() == 0:
            subprocess.run(["chattr", "-i", str(ro)])
        ro.chmod(0o700)
    assert "cannot write in --out" in err


def test_run_cli_ends_a_library_refusal_with_one_line(capsys):
    import stiffjax as sj

    err = _refusal(capsys, lambda: sj.estimate_batch(None, None, None, None))
    assert "expected a TopoMap" in err


def test_families_text_is_names_not_letters():
    assert common.check_families("foam", "gripper") == "physics"
    assert common.check_families("power, exponential") == "law"
    with pytest.raises(SystemExit, match=r"unknown families \['rubber'\]"):
        common.check_families("rubber")


# sims.physical.FAMILIES read through sweeps.common, and what a law sweep's check imports
FAMILY_IMPORTS = """
import sys
from sweeps import common
print(common.check_families("power,linear", "analytic"), "sims" in sys.modules)
fams = common.PHYSICS_FAMILIES
import sims.physical
print(fams is sims.physical.FAMILIES, ",".join(fams), "mujoco" in sys.modules)
"""


def test_physics_families_are_sims_own_read_when_needed(monkeypatch):
    res = subprocess.run(
        [sys.executable, "-c", FAMILY_IMPORTS],
        cwd=ROOT,
        env=dict(os.environ, JAX_PLATFORMS="cpu"),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 0, res.stderr[-2000:]
    assert res.stdout.split("\n")[:2] == ["law False", "True foam,layered,viscoelastic False"]
    monkeypatch.setitem(sys.modules, "sims", None)  # sims not importable
    monkeypatch.delitem(sys.modules, "sims.physical", raising=False)
    assert common.PHYSICS_FAMILIES == () and common.check_families("power") == "law"
    with pytest.raises(SystemExit, match=r"\['foam'\].*the sims package, which cannot be imp"):
        common.check_families("foam", "gripper")


def test_error_percentile_is_infinite_where_its_rank_reaches_an_infinite_error():
    inf, nan = float("inf"), float("nan")
    # 3 entries, p95 at rank 1.9: 0.1 of 2 and 0.9 of inf
    assert common.error_percentile([1.0, 2.0, inf], 95) == inf
    # 21 entries, p95 at rank 19 exactly: the 20th smallest, the inf above it takes no part
    assert common.error_percentile([*range(1, 21), inf], 95) == 20.0
    # 21 entries, two of them inf: rank 19 is an inf
    assert common.error_percentile([*range(1, 20), inf, inf], 95) == inf
    # NaN (a flagged estimate) is an infinite error; median of 4 at rank 1.5 between 2 and 3
    assert common.error_percentile([3.0, nan, 1.0, 2.0], 50) == 2.5
    assert common.error_percentile([3.0, nan, 1.0, 2.0], 75) == inf  # rank 2.25: 3 and inf
    assert common.error_percentile([1.0, inf], 0) == 1.0
    assert np.isnan(common.error_percentile([], 95))
    # finite entries: NumPy's linear percentile (5 entries, p95 at rank 3.8: 4 + 0.8 = 4.8)
    assert common.error_percentile([5.0, 1.0, 3.0, 2.0, 4.0], 95) == pytest.approx(4.8)


def test_exit_now_finishes_the_background_work_and_flushes(tmp_path):
    """common.exit_now: the work queued in the background thread finishes first (a compile
    writing the persistent cache), stdout is flushed, and the process ends with the code."""
    done = tmp_path / "done.txt"
    script = (
        "import time\n"
        "from sweeps import common\n"
        f"common.in_background(lambda: (time.sleep(0.5), open({str(done)!r}, 'w').write('ok')))\n"
        "print('written', end='')\n"
        "common.exit_now(3)\n"
        "print('never')\n"
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert out.returncode == 3, out.stderr
    assert out.stdout == "written"
    assert done.read_text() == "ok"
