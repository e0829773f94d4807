"""Run a command as the N processes of one multi-process JAX run on this machine.

    python -m sweeps.launch --processes 2 --cpu-devices 2 -- \\
        python -m sweeps.umbral --devices all --objects 96 --seeds 2 --out results/fig6_2p

Each process gets what several hosts would each set by hand:
``JAX_COORDINATOR_ADDRESS=127.0.0.1:PORT`` (a free port; the coordinator binds
the loopback interface only, ``JAX_COORDINATOR_BIND_ADDRESS``),
``JAX_NUM_PROCESSES=N`` and ``JAX_PROCESS_ID=i``, and with ``--cpu-devices K``
``JAX_NUM_CPU_DEVICES=K`` (K CPU devices per process).  Process 0 writes to
this terminal as usual; the others' lines are prefixed ``[process i]``.

When a process fails (exits non-zero or is killed), the launcher kills the
others at once, says which one failed and exits with its status; on
``--timeout`` it kills them all (status 124), on Ctrl-C or SIGTERM it
interrupts them (then kills what is left after a few seconds).  Every process
runs in its own process group, which is what is killed, and (Linux) is killed
too if the launcher itself dies: nothing is left running.
"""

from __future__ import annotations

import argparse
import ctypes
import os
import signal
import socket
import subprocess
import sys
import threading
import time

GRACE_S = 5.0  # after Ctrl-C, before the processes still running are killed


def free_port() -> int:
    """A TCP port free on 127.0.0.1 now (another program may take it before the coordinator)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def process_env(i: int, n: int, port: int, cpu_devices: int = 0, base=None) -> dict:
    """The environment of process ``i`` of ``n`` (a copy of ``base``, default ``os.environ``)."""
    env = dict(os.environ if base is None else base)
    env.update(
        JAX_COORDINATOR_ADDRESS=f"127.0.0.1:{port}",
        JAX_COORDINATOR_BIND_ADDRESS=f"127.0.0.1:{port}",
        JAX_NUM_PROCESSES=str(n),
        JAX_PROCESS_ID=str(i),
        PYTHONUNBUFFERED="1",  # (a process killed after a failure has shown its last lines)
    )
    if cpu_devices:
        env["JAX_NUM_CPU_DEVICES"] = str(cpu_devices)
    return env


def _prctl():
    try:
        return ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):  # not Linux: the launcher's own cleanup only
        return None


_PRCTL = _prctl()


def die_with_parent():
    """(In the child, before exec) Linux: be killed if the launcher dies, even by SIGKILL."""
    if _PRCTL is not None:
        _PRCTL(1, signal.SIGKILL)  # PR_SET_PDEATHSIG


def _relay(stream, prefix: str):
    for line in iter(stream.readline, b""):
        sys.stderr.buffer.write(prefix.encode() + line)
        sys.stderr.buffer.flush()
    stream.close()


def _status(code: int) -> str:
    if code < 0:
        try:
            return f"was killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"was killed by signal {-code}"
    return f"exited with status {code}"


def _kill(procs, sig=signal.SIGKILL):
    for p in procs:
        if p.poll() is None:
            try:
                os.killpg(p.pid, sig)
            except ProcessLookupError:
                pass


def run(cmd: list[str], processes: int, cpu_devices: int = 0, port: int = 0, timeout: float = 0):
    """Start ``processes`` copies of ``cmd`` and wait for them.

    Returns:
      0 when every process exits 0; else the failed process's status (128 +
      signal for a killed one), 124 on timeout, 130 on Ctrl-C.
    """
    port = port or free_port()
    procs, relays = [], []
    t0 = time.monotonic()
    try:
        for i in range(processes):
            piped = i > 0
            p = subprocess.Popen(
                cmd,
                env=process_env(i, processes, port, cpu_devices),
                stdout=subprocess.PIPE if piped else None,
                stderr=subprocess.STDOUT if piped else None,
                start_new_session=True,  # its own process group, killed as one
                preexec_fn=die_with_parent,
            )
            procs.append(p)
        for i, p in enumerate(procs[1:], 1):  # (threads after the forks: preexec_fn)
            t = threading.Thread(target=_relay, args=(p.stdout, f"[process {i}] "), daemon=True)
            t.start()
            relays.append(t)
        while True:
            codes = [p.poll() for p in procs]
            failed = [(i, c) for i, c in enumerate(codes) if c not in (None, 0)]
            if failed:
                i, code = failed[0]
                _kill(procs)
                others = sum(c is None for c in codes)
                print(
                    f"error: process {i} of {processes} {_status(code)} after "
                    f"{time.monotonic() - t0:.1f} s"
                    + (f"; killed the {others} still running" if others else ""),
                    file=sys.stderr,
                )
                return 128 - code if code < 0 else code
            if all(c == 0 for c in codes):
                return 0
            if timeout and time.monotonic() - t0 > timeout:
                _kill(procs)
                print(
                    f"error: --timeout {timeout:g} s reached; killed the "
                    f"{sum(c is None for c in codes)} process(es) still running",
                    file=sys.stderr,
                )
                return 124
            time.sleep(0.05)
    except KeyboardInterrupt:
        _kill(procs, signal.SIGINT)
        deadline = time.monotonic() + GRACE_S
        while any(p.poll() is None for p in procs) and time.monotonic() < deadline:
            time.sleep(0.05)
        print("interrupted: stopped every process", file=sys.stderr)
        return 130
    finally:
        _kill(procs)
        for p in procs:
            p.wait()
        for t in relays:
            t.join(timeout=1.0)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m sweeps.launch",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--processes", type=int, default=2, help="number of processes (>= 1)")
    p.add_argument(
        "--cpu-devices",
        type=int,
        default=0,
        help="CPU devices per process (JAX_NUM_CPU_DEVICES; 0 = JAX's default)",
    )
    p.add_argument("--port", type=int, default=0, help="coordinator port on 127.0.0.1 (0 = free)")
    p.add_argument(
        "--timeout", type=float, default=0, help="seconds before every process is killed (0 = none)"
    )
    p.add_argument("cmd", nargs=argparse.REMAINDER, help="-- then the command every process runs")
    return p


def main(argv=None):
    args = build_parser().parse_args(argv)
    cmd = args.cmd[1:] if args.cmd[:1] == ["--"] else args.cmd
    if not cmd:
        raise SystemExit("error: no command: python -m sweeps.launch [options] -- COMMAND ...")
    if args.processes < 1 or args.cpu_devices < 0 or args.timeout < 0:
        raise SystemExit("error: --processes must be >= 1, --cpu-devices and --timeout >= 0")
    if not 0 <= args.port < 65536:
        raise SystemExit(f"error: --port {args.port}: expected 0 (a free one) to 65535")
    # SIGTERM (a CI runner stopping the job) ends the processes like Ctrl-C
    signal.signal(signal.SIGTERM, signal.getsignal(signal.SIGINT))
    sys.exit(run(cmd, args.processes, args.cpu_devices, args.port, args.timeout))


if __name__ == "__main__":
    main()
