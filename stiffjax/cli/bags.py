"""ROS 2 bags -> presses: a joint's position and a force topic, cut into presses at contact.

A bag is read with ``rosbags`` (pure Python, no ROS install:
``pip install 'stiffjax[ros]'``): a rosbag2 folder (sqlite3 or MCAP storage)
or one ``.db3``/``.mcap`` file.  Two topics are read:

* a ``sensor_msgs/msg/JointState`` topic, of which one joint's ``position``;
* a force topic: ``geometry_msgs/msg/WrenchStamped`` or ``geometry_msgs/msg/Wrench``
  (one component of ``force``, ``--axis``) or ``std_msgs/msg/Float64``.

Times are the bag's receive time stamps (one clock for both topics); the
joint's position is interpolated linearly at each force reading's time.

Contact detection: a press begins where the force rises through the
contact force F0 (a reading above F0 after one at or below it) and the
contact lasts until the force falls to F0 - 4 sigma (``--noise``; F0 itself
without noise).  Its first contact, θ0, is where the force is F0:

* without noise, the crossing itself, interpolated between the two readings;
* with noise (one reading's crossing is moved by the noise), where the
  loading ramp reaches F0: a quadratic least-squares fit of F on θ over the
  ramp's readings from F0/2 to F0 + ``RAMP_SIGMA`` σ (the band read off the
  press's monotone fit), solved for F = F0, with its standard error from
  the fit (the noise σ through the ramp's slope).

ΔF = F - F0 and Δθ = θ - θ0, measured in the direction the joint moved up
to the force's peak; a noisy press starts at its contact point (0, 0).
The press is the contact's readings up to the joint's deepest position,
where first reached (what follows is holding or unloading).  Its readings
then go through exactly the checks and noise handling of a CSV press
(:mod:`stiffjax.cli.readings`).  Contacts too short or too weak to be a
press (a single reading, or a rise within 4 sigma) are skipped with a
warning; a contact under way when the bag starts is skipped.

Each press is named ``BAG@SECONDS`` (the bag's name and the crossing's time
stamp), so presses of different bags keep different labels in a map.
"""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import numpy as np

from .errors import CliError, warn
from .readings import Contact, Raw

JOINT_TYPE = "sensor_msgs/msg/JointState"
WRENCH_STAMPED = "geometry_msgs/msg/WrenchStamped"
WRENCH = "geometry_msgs/msg/Wrench"
FLOAT64 = "std_msgs/msg/Float64"
FORCE_TYPES = (WRENCH_STAMPED, WRENCH, FLOAT64)
STORAGE = ("sqlite3", "mcap")


def is_bag(path: str) -> bool:
    """A bag folder, a ``.mcap``/``.db3`` storage file (ROS 2) or a ``.bag`` file (ROS 1)."""
    p = Path(path)
    return p.is_dir() or p.suffix in (".mcap", ".db3", ".bag")


def stamp(t_ns: int) -> str:
    """A bag time stamp as errors name it: ``t=SECONDS.NANOSECONDS s``."""
    t_ns = int(t_ns)
    return f"t={t_ns // 10**9}.{t_ns % 10**9:09d} s"


def raw(path: str, label: str, t_ns: int, dF: float, dtheta: float) -> Raw:
    """A bag reading as read: named by its time stamp, its errors by the bag and object."""
    at = stamp(t_ns)
    return Raw(f"{path}: {at}: object {label!r}: ", at, dF, dtheta)


class Series(NamedTuple):
    """The force readings of a bag with the joint's position at their times."""

    topic: str
    t: np.ndarray  # [readings] int64 ns
    force: np.ndarray  # [readings] the pressing component
    theta: np.ndarray  # [readings] joint position, interpolated at t
    joint_t: np.ndarray  # [joint messages] int64 ns
    joint_pos: np.ndarray


# the ramp the contact point is fitted on reaches F0 + this many σ (and at least 2 F0) ...
RAMP_SIGMA = 20.0
# ... over at least this many readings
RAMP_READINGS = 8


def ramp_contact(theta: np.ndarray, F: np.ndarray, f0: float, noise: float):
    """Where a noisy loading ramp reaches ``f0``: ``(theta0, its standard error)``.

    ``theta``, ``F``: the readings from free space up to the press's deepest
    point, in time order.  The fit band is read off the readings' monotone
    fit (no single reading picks it): from its first value >= F0/2 to its
    first >= F0 + max(``RAMP_SIGMA`` σ, F0); F is fitted as a quadratic in θ
    by least squares (θ is the joint's reading, the noise is F's) and solved
    for F = F0 on the band.  The standard error is the fit's at F0 (noise σ)
    over the ramp's slope there.  None where the band has too few readings.
    """
    from .readings import isotonic

    iso = isotonic(F)
    lo = int(np.searchsorted(iso, 0.5 * f0))
    hi = int(np.searchsorted(iso, f0 + max(RAMP_SIGMA * noise, f0)))
    hi = max(hi, lo + RAMP_READINGS)
    if hi > len(F) or lo >= len(F):
        return None
    th, f = theta[lo:hi], F[lo:hi]
    mid, scale = float(np.mean(th)), float(np.ptp(th)) or 1.0
    u = (th - mid) / scale
    X = np.stack([np.ones_like(u), u, u * u], axis=1)
    coef, *_ = np.linalg.lstsq(X, f, rcond=None)
    # the root of c0 + c1 u + c2 u^2 = f0 on the band: Newton from the linear fit's
    c0, c1, c2 = coef
    if not abs(c1) > 0:
        return None
    x = (f0 - c0) / c1
    for _ in range(20):
        slope = c1 + 2 * c2 * x
        if not abs(slope) > 0:
            return None
        step = (c0 + c1 * x + c2 * x * x - f0) / slope
        x -= step
        if abs(step) < 1e-12:
            break
    slope = c1 + 2 * c2 * x
    if not (np.isfinite(x) and abs(x) <= 1.5 and slope * np.sign(np.mean(np.diff(u))) > 0):
        return None
    v = np.array([1.0, x, x * x])
    cov = np.linalg.pinv(X.T @ X) * noise**2
    std = float(np.sqrt(max(v @ cov @ v, 0.0)) / abs(slope) * scale)
    return float(mid + x * scale), std


def _rosbags():
    try:
        from rosbags.rosbag2 import Reader, ReaderError, StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise CliError(
            "reading a ROS 2 bag needs the rosbags package: pip install 'stiffjax[ros]'."
        ) from None
    return Reader, ReaderError, StoragePlugin, Writer, get_typestore(Stores.ROS2_HUMBLE)


def _pick_topic(path, topics: dict, flag: str, given, types, what: str) -> str:
    listing = ", ".join(f"{n} ({t})" for n, t in sorted(topics.items())) or "no topics"
    if given is not None:
        if given not in topics:
            raise CliError(f"{path}: no topic {given} ({flag}); the bag has {listing}.")
        if topics[given] not in types:
            raise CliError(
                f"{path}: {flag} {given} is a {topics[given]}, not a {' or '.join(types)}; "
                f"the bag has {listing}."
            )
        return given
    found = [n for n, t in topics.items() if t in types]
    if len(found) == 1:
        return found[0]
    how = "no" if not found else f"{len(found)}"
    raise CliError(
        f"{path}: {how} {what} topics ({' or '.join(types)}); name one with {flag} TOPIC; "
        f"the bag has {listing}."
    )


# the series read last in this process, by bag, flags and the bag's files (path, size, mtime)
_SERIES: dict = {}
SERIES_KEPT = 4


def _files(path: str) -> tuple:
    p = Path(path)
    files = sorted(p.rglob("*")) if p.is_dir() else [p]
    return tuple((str(f), f.stat().st_size, f.stat().st_mtime_ns) for f in files if f.is_file())


def read_series(path: str, args) -> Series:
    """The bag's force readings (``--force-topic``, ``--axis``) and joint position
    (``--joint-topic``, ``--joint``) at their times.

    Decoding every message is most of a command's time on a long bag: a bag read
    again in one process (several commands in one Python session) with the same
    flags and unchanged files is the series read before (its arrays read-only).
    """
    flags = tuple(getattr(args, k, None) for k in ("joint_topic", "joint", "force_topic", "axis"))
    try:
        key = (str(Path(path).resolve()), flags, _files(path))
    except OSError:
        key = None
    if key is not None and key in _SERIES:
        return _SERIES[key]
    series = _read_series(path, args)
    for a in series[1:]:
        a.flags.writeable = False
    if key is not None:
        while len(_SERIES) >= SERIES_KEPT:
            _SERIES.pop(next(iter(_SERIES)))
        _SERIES[key] = series
    return series


def _read_series(path: str, args) -> Series:
    Reader, ReaderError, _, _, store = _rosbags()
    if Path(path).is_file() and Path(path).suffix == ".bag":
        raise CliError(
            f"{path}: a ROS 1 bag; convert it to ROS 2 first: rosbags-convert --src {path} "
            f"--dst {Path(path).with_suffix('')}"
        )
    axis = args.axis or "z"
    sign, comp = (-1.0, axis[1]) if axis.startswith("-") else (1.0, axis)
    try:
        with Reader(path) as reader:
            topics = {n: info.msgtype for n, info in reader.topics.items()}
            jt = _pick_topic(
                path, topics, "--joint-topic", args.joint_topic, (JOINT_TYPE,), "joint"
            )
            ft = _pick_topic(path, topics, "--force-topic", args.force_topic, FORCE_TYPES, "force")
            conns = [c for c in reader.connections if c.topic in (jt, ft)]
            joint_t, joint_pos, force_t, force = [], [], [], []
            joint, seen = args.joint, set()
            for conn, t, raw in reader.messages(connections=conns):
                try:
                    msg = store.deserialize_cdr(raw, conn.msgtype)
                except Exception as e:  # a message that does not decode as its declared type
                    raise CliError(
                        f"{path}: {conn.topic} at {stamp(t)}: cannot decode a {conn.msgtype} ({e})."
                    ) from None
                if conn.topic == jt:
                    names = list(msg.name)
                    seen.update(names)
                    if joint is None:
                        if len(names) != 1:
                            raise CliError(
                                f"{path}: {jt} at {stamp(t)} has joints "
                                f"{', '.join(names) or 'none'}: name the pressing one with "
                                "--joint NAME."
                            )
                        joint = names[0]
                    # a publisher may split the joints over messages: keep those with this one
                    if joint in names and names.index(joint) < len(msg.position):
                        joint_t.append(t)
                        joint_pos.append(float(msg.position[names.index(joint)]))
                else:
                    if conn.msgtype == FLOAT64:
                        v = float(msg.data)
                    else:
                        w = msg.wrench if conn.msgtype == WRENCH_STAMPED else msg
                        v = float(getattr(w.force, comp))
                    force_t.append(t)
                    force.append(sign * v)
    except ReaderError as e:
        raise CliError(f"{path}: cannot read the bag ({e}).") from None
    except FileNotFoundError:
        raise CliError(f"{path}: no such bag.") from None
    if not force_t:
        raise CliError(f"{path}: topic {ft} has no messages.")
    if not joint_t:
        if not seen:
            raise CliError(f"{path}: topic {jt} has no messages.")
        raise CliError(
            f"{path}: {jt} has no position of joint {joint!r} (--joint); its joints are "
            f"{', '.join(sorted(seen))}."
        )
    jt_ns, ft_ns = np.asarray(joint_t, np.int64), np.asarray(force_t, np.int64)
    pos, f = np.asarray(joint_pos, float), np.asarray(force, float)
    bad = ~np.isfinite(f)
    if bad.any():
        i = int(np.argmax(bad))
        raise CliError(f"{path}: {ft} at {stamp(ft_ns[i])}: force {f[i]}; use finite readings.")
    bad = ~np.isfinite(pos)
    if bad.any():
        i = int(np.argmax(bad))
        raise CliError(
            f"{path}: {jt} at {stamp(jt_ns[i])}: position {pos[i]}; use finite readings."
        )
    # the joint's position at each force reading, where joint readings bracket it
    keep = (ft_ns >= jt_ns[0]) & (ft_ns <= jt_ns[-1])
    if not keep.any():
        raise CliError(
            f"{path}: {ft} ({stamp(ft_ns[0])}..{stamp(ft_ns[-1])}) and {jt} "
            f"({stamp(jt_ns[0])}..{stamp(jt_ns[-1])}) do not overlap in time."
        )
    ft_ns, f = ft_ns[keep], f[keep]
    t0 = jt_ns[0]
    theta = np.interp((ft_ns - t0).astype(float), (jt_ns - t0).astype(float), pos)
    return Series(ft, ft_ns, f, theta, jt_ns, pos)


def cut_contacts(path: str, series: Series, f0: float, noise: float) -> list[Contact]:
    """The presses of a force series (see the module doc), as readings not yet checked."""
    F, t = series.force, series.t
    tol = 4.0 * noise
    idx = np.arange(len(F))
    last_up = np.maximum.accumulate(np.where(F > f0, idx, -1))
    last_down = np.maximum.accumulate(np.where(F <= f0 - tol, idx, -1))
    inside = last_up > last_down  # in contact at reading i (hysteresis of 4 sigma)
    starts = np.flatnonzero(inside[1:] & ~inside[:-1]) + 1
    ends = np.flatnonzero(~inside[1:] & inside[:-1]) + 1
    if inside[0]:
        warn(
            f"{path}: {series.topic} is above --contact-force {f0:g} from its first reading "
            f"({stamp(t[0])}): that contact has no first contact and is skipped."
        )
    if len(starts) == 0:
        raise CliError(
            f"{path}: no contact on {series.topic}: its force never rises through --contact-force "
            f"{f0:g} (it reads {F.min():.4g} .. {F.max():.4g}); check --axis and --contact-force."
        )
    stem = Path(path).stem
    t0 = series.joint_t[0]
    out, weak = [], []
    prev_end = 0
    for k in starts:
        after = ends[ends > k]
        e = int(after[0]) if len(after) else len(F)
        begin, prev_end = prev_end, e
        # first contact: where the force crossed F0, between readings k-1 and k
        frac = (f0 - F[k - 1]) / (F[k] - F[k - 1])
        t_c = float(t[k - 1] - t0) + frac * float(t[k] - t[k - 1])
        theta0 = float(np.interp(t_c, (series.joint_t - t0).astype(float), series.joint_pos))
        # the joint presses the way it moved up to the force's peak; the press ends where it is
        # deepest (first reached): what follows is holding or unloading
        d = series.theta[k:e] - theta0
        direction = -1.0 if d[int(np.argmax(F[k:e]))] < 0 else 1.0
        end = k + int(np.argmax(direction * d))
        if end == k or F[k : end + 1].max() - f0 <= tol:
            weak.append(k)
            continue
        theta0_std, first = 0.0, k
        if noise > 0:  # the ramp's F0, not one noisy reading's crossing
            # the ramp from where the approach starts (the joint's last shallowest point)
            back = direction * series.theta[begin : k + 1]
            begin += len(back) - 1 - int(np.argmin(back[::-1]))
            fit = ramp_contact(series.theta[begin : end + 1], F[begin : end + 1], f0, noise)
            if fit is None:
                weak.append(k)
                continue
            theta0, theta0_std = fit
            d = direction * (series.theta[begin : end + 1] - theta0)
            rel = (t[begin : end + 1] - t0).astype(float)
            t_c = float(np.interp(0.0, d, rel)) if np.all(np.diff(d) > 0) else t_c
            first = begin + int(np.argmax(d > 0))
        label = f"{stem}@{(t_c + float(t0)) / 1e9:.3f}"
        pts = [
            raw(path, label, t[i], float(F[i] - f0), float(direction * (series.theta[i] - theta0)))
            for i in range(first, end + 1)
        ]
        if noise > 0:  # the press starts at its contact point
            pts = [raw(path, label, int(t_c) + int(t0), 0.0, 0.0)] + pts
        out.append(Contact(label, pts, theta0, theta0_std, direction))
    if weak:
        warn(
            f"{path}: {len(weak)} contact(s) on {series.topic} too short or weak for a press "
            f"(a single reading, or a rise within 4 sigma = {tol:g}) skipped, the first at "
            f"{stamp(t[weak[0]])}."
        )
    if not out:
        raise CliError(f"{path}: no press on {series.topic}: every contact was too short or weak.")
    return out


def contacts(path: str, flags, f0: float, noise: float) -> list[Contact]:
    """A bag's contacts: :func:`read_series` (``flags``: the topics, joint and axis) cut by
    :func:`cut_contacts`."""
    return cut_contacts(path, read_series(path, flags), f0, noise)


def write_bag(
    path,
    joint_t,
    joint_pos,
    force_t,
    force,
    *,
    joint: str = "joint",
    joint_topic: str = "/joint_states",
    force_topic: str = "/wrench",
    force_type: str = WRENCH_STAMPED,
    axis: str = "z",
    storage: str = "sqlite3",
) -> None:
    """Write a joint's positions and a force series as a ROS 2 bag (the inverse of
    :func:`read_series`): for tests, and to bring other logs to the bag commands.

    Times are int ns; each message's header stamp is its bag time.  The force
    goes into ``axis`` of a wrench (negated for ``-x`` etc.) or a Float64's data.
    """
    _, _, StoragePlugin, Writer, store = _rosbags()
    T = store.types
    sign, comp = (-1.0, axis[1]) if axis.startswith("-") else (1.0, axis)

    def header(t):
        return T["std_msgs/msg/Header"](
            stamp=T["builtin_interfaces/msg/Time"](sec=int(t) // 10**9, nanosec=int(t) % 10**9),
            frame_id="",
        )

    def force_msg(t, v):
        if force_type == FLOAT64:
            return T[FLOAT64](data=sign * float(v))
        xyz = {c: (sign * float(v) if c == comp else 0.0) for c in "xyz"}
        w = T[WRENCH](
            force=T["geometry_msgs/msg/Vector3"](**xyz),
            torque=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
        )
        return w if force_type == WRENCH else T[WRENCH_STAMPED](header=header(t), wrench=w)

    def joint_msg(t, p):
        return T[JOINT_TYPE](
            header=header(t),
            name=[joint],
            position=np.array([p], float),
            velocity=np.zeros(0),
            effort=np.zeros(0),
        )

    events = [(int(t), 0, float(p)) for t, p in zip(joint_t, joint_pos)]
    events += [(int(t), 1, float(v)) for t, v in zip(force_t, force)]
    events.sort(key=lambda e: (e[0], e[1]))
    with Writer(path, version=9, storage_plugin=StoragePlugin[storage.upper()]) as w:
        cj = w.add_connection(joint_topic, JOINT_TYPE, typestore=store)
        cf = w.add_connection(force_topic, force_type, typestore=store)
        for t, kind, v in events:
            if kind == 0:
                w.write(cj, t, store.serialize_cdr(joint_msg(t, v), JOINT_TYPE))
            else:
                w.write(cf, t, store.serialize_cdr(force_msg(t, v), force_type))
