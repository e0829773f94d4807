"""Multi-process sweeps: several JAX processes on this machine joined by ``jax.distributed``
(CPU devices, gloo collectives), checked against the one-process sweep.

Every process runs in its own process group under a time limit and the group is killed
when a test ends, whatever happened: nothing outlives a test.
"""

import csv
import os
import signal
import subprocess
import sys
import time

import pytest

from sweeps import common, launch, sharding, umbral

from .conftest import MULTI_SWEEP

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SWEEP = MULTI_SWEEP  # (tests/sweeps/conftest.py: uneven over processes, devices and units)
# The two ways of docs/scaling.md ("Scaling past one device"): the variables each host sets by hand,
# and the launcher on one box.
BY_HAND = ("JAX_COORDINATOR_ADDRESS=", "JAX_NUM_PROCESSES=", "JAX_PROCESS_ID=")
LAUNCH = "python -m sweeps.launch --processes 2 --cpu-devices 2 -- python -m sweeps.umbral"
LIMIT_S = 300  # per launch: the sweeps take 10-90 s on a loaded 2-core box
DIST_TIMEOUT_S = 10  # STIFFJAX_DIST_TIMEOUT_S of the processes: how long a lost peer may go unseen
EXACT = ("umbral_percent", "seed", "objects", "map_size", "novel_fraction", "dropped", "unpressed")


def _env(**extra):
    env = dict(os.environ, JAX_PLATFORMS="cpu", STIFFJAX_DIST_TIMEOUT_S=str(DIST_TIMEOUT_S))
    for k in ("XLA_FLAGS", "JAX_NUM_CPU_DEVICES", *sharding.ENV, sharding.ABORT_ENV):
        env.pop(k, None)
    env.update(extra)
    return env


class Processes:
    """Commands started in their own process groups, output to files; killed on exit."""

    def __init__(self, logs):
        self.logs, self.procs, self.files = logs, [], []

    def start(self, cmd, env):
        f = open(self.logs / f"p{len(self.procs)}.log", "wb")
        self.files.append(f)
        self.procs.append(
            subprocess.Popen(
                cmd,
                cwd=ROOT,
                env=env,
                stdout=f,
                stderr=subprocess.STDOUT,
                start_new_session=True,  # (no preexec_fn: a fork of this JAX process runs no code)
            )
        )

    def wait(self, limit=LIMIT_S):
        """Exit status and exit time (monotonic) of each; fails the test past ``limit``."""
        t_end = time.monotonic() + limit
        codes, at = [None] * len(self.procs), [None] * len(self.procs)
        while None in codes:
            for i, p in enumerate(self.procs):
                if codes[i] is None and p.poll() is not None:
                    codes[i], at[i] = p.returncode, time.monotonic()
            if time.monotonic() > t_end:
                pytest.fail(f"processes still running after {limit} s: {codes}\n{self.output()}")
            time.sleep(0.05)
        return codes, at

    def output(self, i=None):
        idx = range(len(self.procs)) if i is None else [i]
        return "\n".join(
            f"--- process {k}\n" + (self.logs / f"p{k}.log").read_text(errors="replace")[-4000:]
            for k in idx
        )

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        for p in self.procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
            p.wait()
        for f in self.files:
            f.close()


def _rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def _assert_same_csv(one, many, rows=15):
    """Map sizes and novel fractions identical; errors equal up to float32 rounding (one ulp
    of a Δθ, ~1e-7 relative, moves an error in percent by ~1e-5)."""
    a, b = _rows(one), _rows(many)
    assert len(a) == len(b) == rows
    for ra, rb in zip(a, b):
        assert {k: ra[k] for k in EXACT} == {k: rb[k] for k in EXACT}
        for k in ra:
            assert float(ra[k]) == pytest.approx(float(rb[k]), rel=1e-4, abs=5e-5), k


@pytest.fixture(scope="module")
def reference(one_device_sweep):
    """The one-process, one-device sweep (in this process)."""
    return one_device_sweep / "umbral.csv"


@pytest.fixture(scope="module")
def killed(tmp_path_factory):
    """2 processes x 2 CPU devices started by hand (docs/scaling.md's variables, on 127.0.0.1);
    process 1 dies after its 2nd unit: the training curves, then its simulation chunk
    (sim_s1_c0; process 0 simulated sim_s0_c0; sim_s2_c0 is the next round's)."""
    tmp = tmp_path_factory.mktemp("killed")
    out, port = tmp / "out", launch.free_port()
    with Processes(tmp) as ps:
        for i in range(2):
            env = _env(
                JAX_COORDINATOR_ADDRESS=f"127.0.0.1:{port}",
                JAX_COORDINATOR_BIND_ADDRESS=f"127.0.0.1:{port}",  # (loopback only)
                JAX_NUM_PROCESSES="2",
                JAX_PROCESS_ID=str(i),
                JAX_NUM_CPU_DEVICES="2",
                **({sharding.ABORT_ENV: "2"} if i == 1 else {}),
            )
            cmd = [sys.executable, "-m", "sweeps.umbral", *SWEEP, "--devices", "all"]
            ps.start([*cmd, "--out", str(out)], env)
        codes, at = ps.wait()
    return out, codes, at, ps, _listing(out)  # (the folder before a rerun)


def _listing(out):
    """The folder's deliverables and its resume units (``units/``)."""
    units = out / "units"
    return sorted(os.listdir(out)) + sorted(
        f"units/{n}" for n in (os.listdir(units) if units.is_dir() else [])
    )


def test_a_dead_process_stops_the_others(killed):
    out, codes, at, ps, left = killed
    assert codes[1] == 130 and "interrupted (process 1 of 2)" in ps.output(1), ps.output()
    assert codes[0] != 0 and at[0] - at[1] < DIST_TIMEOUT_S + 20, (at, ps.output(0))
    text = ps.output(0)
    assert (
        "process 0 of 2 stopped" in text or "JAX distributed service detected fatal errors" in text
    ), text
    # the units finished before the death, saved by process 0 (sim_s1_c0 computed by process 1)
    assert left == [
        "config.json",
        "units",
        "units/sim_s0_c0.npz",
        "units/sim_s1_c0.npz",
        "units/train.npz",
    ]


@pytest.fixture(scope="module")
def resumed(killed, tmp_path_factory):
    """The same sweep rerun into the same folder, through the launcher."""
    out, *_ = killed
    saved = {n: os.stat(out / n).st_mtime_ns for n in _listing(out) if n.endswith(".npz")}
    cmd = [sys.executable if w == "python" else w for w in LAUNCH.split()]
    at = cmd.index("--")  # (the launcher kills its processes before this test would)
    cmd = [*cmd[:at], "--timeout", str(LIMIT_S - 30), *cmd[at:], *SWEEP, "--devices", "all"]
    with Processes(tmp_path_factory.mktemp("resumed")) as ps:
        ps.start([*cmd, "--out", str(out)], _env())
        codes, _ = ps.wait()
    assert codes == [0], ps.output()
    return out, saved, ps.output(0)


def test_rerun_resumes_and_csv_equals_one_process(resumed, reference):
    out, saved, text = resumed
    assert all(os.stat(out / n).st_mtime_ns == t for n, t in saved.items())  # none recomputed
    _assert_same_csv(reference, out / "umbral.csv")
    # only process 0 reports (process 1's lines are prefixed by the launcher) and writes: the
    # folder is the one a one-process sweep writes
    assert "Fig. 6 sweep" in text and "[process 1] Fig. 6" not in text
    assert _listing(out) == _listing(reference.parent)


MJX = ["--platform", "gripper", "--objects", "9", "--umbrals", "0,100", "--seeds", "2"]
MJX += ["--train", "4", "--no-progress", "--no-plot"]


@pytest.mark.skipif(
    os.environ.get("STIFFJAX_TEST_MULTIHOST_MJX") != "1",
    reason="~60 s of CPU (each process compiles the MJX press program: no persistent cache "
    "across processes on CPU); STIFFJAX_TEST_MULTIHOST_MJX=1 runs it",
)
def test_mjx_two_processes_csv_equals_one_process(tmp_path):
    umbral.main([*MJX, "--devices", "1", "--out", str(tmp_path / "one")])
    cmd = [sys.executable, "-m", "sweeps.launch", "--processes", "2", "--cpu-devices", "1"]
    cmd += ["--timeout", str(LIMIT_S - 30), "--", sys.executable, "-m", "sweeps.umbral", *MJX]
    with Processes(tmp_path) as ps:
        ps.start([*cmd, "--devices", "all", "--out", str(tmp_path / "two")], _env())
        codes, _ = ps.wait()
        assert codes == [0], ps.output()
    _assert_same_csv(tmp_path / "one" / "umbral.csv", tmp_path / "two" / "umbral.csv", rows=4)


def test_docs_show_the_commands_run_here():
    with open(os.path.join(ROOT, "docs", "scaling.md")) as f:
        section = f.read()
    assert LAUNCH in section and all(v in section for v in BY_HAND), (
        "docs/scaling.md should show the commands tests/sweeps/test_launch.py "
        f"runs: {LAUNCH!r} and {BY_HAND}"
    )


# -- the launcher itself (no JAX) ------------------------------------------------------------

CHILD = (
    "import os, sys, time; i = int(os.environ['JAX_PROCESS_ID']); "
    "open(os.path.join(sys.argv[1], str(i)), 'w').write(str(os.getpid())); "
    "assert os.environ['JAX_NUM_PROCESSES'] == '3'; "
    "assert os.environ['JAX_COORDINATOR_ADDRESS'].startswith('127.0.0.1:'); "
    "time.sleep(0.5); sys.exit(3) if i == 1 else time.sleep(120)"
)


def test_launcher_kills_the_others_when_one_fails(tmp_path):
    cmd = [sys.executable, "-m", "sweeps.launch", "--processes", "3", "--"]
    t0 = time.monotonic()
    res = subprocess.run(
        [*cmd, sys.executable, "-c", CHILD, str(tmp_path)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert res.returncode == 3 and time.monotonic() - t0 < 30, res.stderr
    assert "process 1 of 3 exited with status 3" in res.stderr
    assert "killed the 2 still running" in res.stderr
    for i in (0, 2):
        with pytest.raises(ProcessLookupError):  # the sleepers are gone, not orphaned
            os.kill(int((tmp_path / str(i)).read_text()), 0)


def test_launcher_timeout_and_options(tmp_path):
    res = subprocess.run(
        [sys.executable, "-m", "sweeps.launch", "--processes", "2", "--timeout", "1"]
        + ["--", sys.executable, "-c", "import time; time.sleep(120)"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert res.returncode == 124 and "--timeout 1 s reached" in res.stderr
    with pytest.raises(SystemExit, match="no command"):
        launch.main(["--processes", "2"])
    with pytest.raises(SystemExit, match="--processes"):
        launch.main(["--processes", "0", "--", "true"])
    env = launch.process_env(2, 4, 1234, cpu_devices=2, base={})
    assert env["JAX_PROCESS_ID"] == "2" and env["JAX_NUM_PROCESSES"] == "4"
    assert env["JAX_COORDINATOR_BIND_ADDRESS"] == "127.0.0.1:1234"
    assert env["JAX_NUM_CPU_DEVICES"] == "2"


# -- refusals, before anything starts (in this process) -------------------------------------


@pytest.mark.parametrize(
    "env, match",
    [
        ({"JAX_COORDINATOR_ADDRESS": "127.0.0.1:1"}, "set JAX_NUM_PROCESSES"),
        ({"JAX_COORDINATOR_ADDRESS": "nohost", "JAX_NUM_PROCESSES": "2"}, "host:port"),
        (
            {"JAX_COORDINATOR_ADDRESS": "h:1", "JAX_NUM_PROCESSES": "2", "JAX_PROCESS_ID": "2"},
            "JAX_PROCESS_ID=2 must be in 0..1",
        ),
    ],
)
def test_bad_distributed_variables_refused(monkeypatch, env, match):
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    with pytest.raises(SystemExit, match=match):
        sharding.distributed_env()


def test_one_device_per_process_refused(monkeypatch, tmp_path):
    monkeypatch.setenv("JAX_COORDINATOR_ADDRESS", "127.0.0.1:1")
    monkeypatch.setenv("JAX_NUM_PROCESSES", "2")
    monkeypatch.setenv("JAX_PROCESS_ID", "0")
    with pytest.raises(SystemExit, match="use --devices all"):
        umbral.main([*SWEEP, "--devices", "1", "--out", str(tmp_path / "x")])
    monkeypatch.setenv(sharding.TIMEOUT_ENV, "soon")
    with pytest.raises(SystemExit, match="STIFFJAX_DIST_TIMEOUT_S"):
        sharding.init_distributed("all")
    assert not os.path.exists(tmp_path / "x")


DAMAGED_UNIT = """
import sys
from sweeps import common, sharding
sharding.init_distributed()
with sharding.fail_fast():
    folder = sharding.ProcessFolder(sys.argv[1], {"seed": 1})
    common.run_cli(lambda _: folder.unit("u0", lambda: {"x": [0]}), None)
"""


def test_damaged_unit_is_named_by_every_process(tmp_path):
    """Two processes resuming from a folder whose saved unit is cut: each exits with status 2 and
    the one line naming the file (process 0 reads it; the others get its verdict)."""
    out = tmp_path / "out"
    folder = common.RunFolder(str(out), {"seed": 1})
    folder.unit("u0", lambda: {"x": [0, 1, 2]})
    folder.close()
    unit = out / "units" / "u0.npz"
    unit.write_bytes(unit.read_bytes()[:100])
    cmd = [sys.executable, "-m", "sweeps.launch", "--processes", "2", "--timeout", "120", "--"]
    res = subprocess.run(
        [*cmd, sys.executable, "-c", DAMAGED_UNIT, str(out)],
        cwd=ROOT,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert res.returncode == 2, res.stderr[-3000:]
    named = f"error: resume unit {unit} is damaged"
    lines = [ln for ln in res.stderr.splitlines() if named in ln]
    assert lines and all("delete it to recompute it" in ln for ln in lines), res.stderr[-3000:]
    assert "Traceback" not in res.stderr and "stopped" not in res.stderr, res.stderr[-3000:]
