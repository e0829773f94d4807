"""``stiffjax`` command line: learn a map from a robot's presses, estimate grasps, grow the map.

    stiffjax learn INPUT --out map.npz
    stiffjax estimate map.npz INPUT --force 5.0 [--json] [--out FILE]
    stiffjax add map.npz INPUT [--out-map FILE]
    stiffjax stream map.npz INPUT --force 5.0 --umbral 0,10,100 [--out FILE]
                    [--out-map FILE] [--fig6 DIR]
    stiffjax info map.npz

INPUT is a CSV file or a ROS 2 bag (below).

CSV files (a header row, comma-separated, ``#`` comment lines allowed):

* ``curves.csv`` (learn) and ``presses.csv`` (add): full presses, one row
  per reading, columns ``object,dF,dtheta``: an object label (any text; rows
  of one object together, in press order), the force increment from first
  contact ΔF = F - F_0 [N] and the joint displacement from first contact Δθ
  (mm, rad... the map keeps your unit).  Each object needs >= 2 readings with
  Δθ strictly increasing and ΔF not decreasing.  ``add`` skips (``--strict``:
  refuses) a press that stops short of the map's force range (with
  ``--noise``, one within 10 SIGMA is extended to it by its own fit) or
  whose label the map has.
* ``samples.csv`` (estimate): the unknown object's initial samples, columns
  ``dF,dtheta`` (same units), >= 2 rows.  A log of many grasps adds an
  ``object`` column (``object,dF,dtheta``, rows of one object together, in
  sampling order, >= 2 per object; counts may differ) and optionally a
  ``force`` column: that object's desired grasp force F_T [N], the same on
  all its rows, instead of ``--force``.  The output is then one row per
  object, in file order: CSV ``object,dtheta,dp,column,novel,status,flags,
  theta0,theta0_std,theta_T,dtheta_std,refused`` (status: the
  ``stiffjax.Status`` bitfield, 0 = ok; flags: its names joined by ``|``;
  theta0 and theta_T a bag press's contact point and joint command;
  dtheta_std: the standard deviation of dtheta from the readings' noise,
  stiffjax.cli.uncertainty; refused: why a press was skipped; a
  non-finite value is empty, flagged non-finite)
  or, with ``--json``, a list of the one-object JSON records plus ``object``.
* ``log.csv`` (stream): the objects met one after another, columns
  ``object,kind,dF,dtheta`` and optionally ``force`` (as in samples.csv):
  rows of one object together, objects in time order; ``kind`` is
  ``sample`` for its initial samples (the same number for every object) or
  ``press`` for the readings of its full press, where the robot pressed it
  through the map's range (an object without press rows is estimated and
  never learned).  The output is one row per object and U: CSV
  ``object,umbral,target_dF,dtheta,dp,column,novel,pressed,learned,
  learn_refused,extended_dF,map_size,status,flags,measured_dtheta,
  error_percent,theta0,theta0_std,theta_T,dtheta_std`` (measured_dtheta:
  the object's own press at the target, where it has one; error_percent:
  the estimate's error against it; learn_refused: why a pressed object was
  not learned; extended_dF: how far its press was extended to the map's
  top), or a JSON list of the same records.

Raw readings of a noisy force sensor: pass ``--noise SIGMA`` (its standard
deviation [N]) to any command.  A ΔF down to -6 SIGMA (a reading just past
contact, below F_0) then counts as 0, and a press becomes its monotone fit:
the isotonic regression of its ΔF on Δθ, one point per block of readings
it pools (their mean ΔF at their mean Δθ).  A repeated Δθ is merged.  A
back-off is a sustained fall: the mean of 5 consecutive readings more than
4 SIGMA below the highest such mean before it (no single reading is one).
A press refused for its readings is skipped with a warning and listed in
the output; ``--strict`` stops instead.

ROS 2 bags (``pip install 'stiffjax[ros]'``): a rosbag2 folder (sqlite3 or
MCAP storage) or one ``.db3``/``.mcap`` file, with a
``sensor_msgs/msg/JointState`` topic (``--joint-topic``, ``--joint NAME``)
and a force topic (``--force-topic``: ``geometry_msgs/msg/WrenchStamped`` or
``geometry_msgs/msg/Wrench``, component ``--axis``, or
``std_msgs/msg/Float64``); each defaults to the bag's only topic of its
type.  Times are the bag's time stamps; the joint's position is
interpolated at each force reading.  A contact begins where the force
rises through ``--contact-force F0`` (the sensor tared to 0 off contact;
with ``--noise``, F0 must be above 4 SIGMA) and lasts until the force falls
back to F0 - 4 SIGMA.  Its contact point θ0 is where the force is F0: the
crossing without noise; with noise, where a quadratic fit of the loading
ramp (F0/2 .. F0 + max(20 SIGMA, F0)) reads F0, with its standard error.
ΔF = F - F0, Δθ from θ0 in the direction the joint moved, and the press is
its readings up to the joint's deepest position, checked and cleaned
exactly as a CSV press.  Each press is one object, named ``BAG@SECONDS``
after its contact; its rows carry ``theta0`` and the joint command
``theta_T``.  ``learn`` and ``add`` take the presses; ``estimate`` and
``stream`` sample each press at ``--samples N`` force levels F0 + SPAN x
dF_max x k/N, k = 1..N (``--sample-span SPAN``, default 3 and 0.5): its
first reading at or above each, or with ``--noise`` where the press's
straight-line fit over its points within 10 SIGMA of the level reaches
it; and ``stream`` learns a novel press ``add``
would learn.  Errors name the bag, topic and time stamp.

The map file remembers how it was learned: ``learn`` stores the joint,
topics, axis, F0, SIGMA, units, ΔF range, the DP noise floor with a
suggested U, and the stiffjax version; later commands take each of those
flags the map holds as its default, whatever other flags are given, and
refuse a different value (``--force-unit``, ``--dtheta-unit`` too);
``stiffjax info MAP`` prints them.

Errors name the file, the row (or time stamp) and the fix, exit with status
2 and write nothing.  The map covers ΔF up to the smallest top force of the
presses: ``learn`` warns when a press stops below 90 % of the median top
force.
"""

from .errors import EXIT_BAD_INPUT, CliError
from .main import build_parser, main

__all__ = ["CliError", "EXIT_BAD_INPUT", "build_parser", "main"]
