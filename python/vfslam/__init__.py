"""vfslam from Python: 2-D pose-graph SLAM with numpy arrays in and out.

A :class:`Graph` holds one vfslam handle (its arena is sized from the graph you give; the
``max_nodes``/``max_edges``/``max_gps_fixes`` keywords leave room for streaming).  Build it from
arrays or read it from a g2o/TORO file, solve it with any ``vfslam_config`` field as a keyword,
and read the poses back as an ``(n, 3)`` array::

    import vfslam
    g = vfslam.Graph.from_file("intel.g2o")
    stats = g.solve(method="full")            # every vfslam_config field is a keyword
    xyt = g.poses()                           # (n, 3): x, y [m], theta [rad], map frame
    ids = g.ids                               # (n,) int64, the same row order

Frames and units (those of include/vfslam/vfslam.h):

* **map frame**: the first keyframe added (for files: the smallest id) is the origin, heading 0;
  positions in metres, headings in radians in [-pi, pi], counter-clockwise from the x axis.
* **edge measurement** ``(dx, dy, dtheta)``: the pose of ``to_id`` in the frame of ``from_id``
  (g2o ``EDGE_SE2``): metres, metres, radians.
* **information**: the upper triangle of the 3x3 information matrix over (dx, dy, dtheta),
  ``I11 I12 I13 I22 I23 I33`` (units 1/m^2, 1/(m rad), 1/rad^2); a ``(m, 3, 3)`` array is also
  accepted (its upper triangle is used).
* **GPS**: WGS84 latitude/longitude in degrees (``gps=``), or local east/north metres
  (``gps_local=``), with a horizontal standard deviation in metres; :meth:`Graph.poses` with
  ``frame="enu"`` gives poses in east/north metres (heading from east, CCW).
* **times** in the stats: milliseconds of wall clock.

Enum-valued config fields take their names as strings (``method="seed"|"decoupled"|"full"``,
``weighting="scalar"|"covariance"``, ``linear_solver="qr"|"cholesky"``,
``outliers="keep"|"reject"``, ``policy="on_demand"|"every_n_keyframes"|"loop_closure"|
"time_budget"``, ``certify="off"|"check"|"restart"``) or the C enum's integer value; the config
and stats dicts give them back as strings.

Every failure raises a subclass of :class:`Error` carrying ``code`` (the library's negative
vfslam_error) and ``message`` (vfslam_last_error()); see :mod:`vfslam._errors`.  Solves and file
loads release the GIL: graphs solve in parallel on threads (one graph per thread).
"""
import collections
import operator

import numpy as np

from . import _vfslam
from ._errors import *  # noqa: F401,F403  (the exception classes)
from ._errors import BY_CODE, Error, InvalidArgument

_vfslam._register_errors(dict(BY_CODE))

__version__ = _vfslam.VERSION
__all__ = ["Graph", "EdgeStatus", "Simulation", "simulate", "config_default", "CONFIG_FIELDS",
           "SENSORS", "VERDICTS", "SOURCES", "strerror"] + list(_errors.__all__)  # noqa: F405

#: vfslam_sensor names by value (the ``sensors`` array holds these values)
SENSORS = ("odometry", "imu", "wheel", "lidar", "camera", "loop_closure")
#: vfslam_verdict names by value (:class:`EdgeStatus` ``verdict``)
VERDICTS = ("unchecked", "accepted", "rejected_cycle", "rejected_chi2", "readmitted")
#: vfslam_pose_source names by value (:meth:`Graph.sources`)
SOURCES = ("none", "propagated", "solved")
#: the fields of vfslam_config, in the struct's order: each is a keyword of solve()/configure()
CONFIG_FIELDS = _vfslam.config_fields()

strerror = _vfslam.strerror


def config_default():
    """vfslam_config_default() as a dict (enum fields by name)."""
    return _vfslam.config_default()


def _bad(message):
    return InvalidArgument(-1, message)


def _int_array(a, name, shape):
    """`a` as a C-contiguous int64 array of `shape` (-1: any length); integers only."""
    arr = np.asarray(a)
    if arr.dtype.kind not in "iu" or arr.dtype == np.bool_:
        if not (arr.size == 0 and arr.dtype.kind == "f"):
            raise _bad("%s: integer ids are needed, got dtype %s" % (name, arr.dtype))
    if arr.dtype.kind == "u" and arr.size and arr.max() > np.iinfo(np.int64).max:
        raise _bad("%s: an id above INT64_MAX" % name)
    arr = np.ascontiguousarray(arr, dtype=np.int64)
    _check_shape(arr, name, shape)
    return arr


def _float_array(a, name, shape):
    """`a` as a C-contiguous float64 array of `shape`; real numbers only (NaN is the library's
    to refuse, with NotFinite)."""
    arr = np.asarray(a)
    if arr.dtype.kind not in "fiu" or arr.dtype == np.bool_:
        raise _bad("%s: real numbers are needed, got dtype %s" % (name, arr.dtype))
    arr = np.ascontiguousarray(arr, dtype=np.float64)
    _check_shape(arr, name, shape)
    return arr


def _check_shape(arr, name, shape):
    if arr.ndim != len(shape) or any(s not in (-1, d) for s, d in zip(shape, arr.shape)):
        want = "(%s)" % ", ".join("n" if s == -1 else str(s) for s in shape)
        raise _bad("%s: shape %s, expected %s" % (name, arr.shape, want))


def _information(info, m):
    """(m, 6) upper triangles from an (m, 6) or (m, 3, 3) array."""
    arr = np.asarray(info)
    if arr.ndim == 3:
        arr = _float_array(arr, "information", (m, 3, 3))
        return np.ascontiguousarray(arr[:, [0, 0, 0, 1, 1, 2], [0, 1, 2, 1, 2, 2]])
    return _float_array(arr, "information", (m, 6))


def _sensors(sensors, m):
    if sensors is None:
        return None
    arr = np.asarray(sensors)
    if arr.dtype.kind in "US":
        lookup = {s: k for k, s in enumerate(SENSORS)}
        try:
            arr = np.array([lookup[str(s)] for s in arr.reshape(-1)], dtype=np.int32)
        except KeyError as e:
            raise _bad("sensors: unknown sensor %s (one of %s)" % (e, ", ".join(SENSORS)))
    elif arr.dtype.kind not in "iu" or arr.dtype == np.bool_:
        raise _bad("sensors: integer sensor values are needed, got dtype %s" % arr.dtype)
    elif arr.size and (arr.min() < -2**31 or arr.max() >= 2**31):
        raise _bad("sensors: a value outside int32")
    arr = np.ascontiguousarray(arr, dtype=np.int32)
    _check_shape(arr, "sensors", (m,))
    return arr


def _scalar_id(v, name="id"):
    try:
        i = operator.index(v)
    except TypeError:
        raise _bad("%s: an integer is needed, not %s" % (name, type(v).__name__)) from None
    if not -2**63 <= i < 2**63:
        raise _bad("%s: %d is outside int64" % (name, i))
    return i


def _scalar(v, name):
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise _bad("%s: a real number is needed, not %s" % (name, type(v).__name__))
    return float(v)


def _limit(given, needed, name):
    if given is None:
        return max(needed, 1) if name != "max_gps_fixes" else needed
    return _scalar_id(given, name)


#: What the last solve made of each edge (vfslam_get_edge_status), row k = edge k in the order
#: added: ``verdict`` int8 (values index VERDICTS), ``verdict_name`` list of str, ``chi2`` float64
#: (e' Omega e at the solution, NaN before one), ``paths``/``paths_disagreeing`` uint32 (§6
#: alternative paths compared / failing the chi2 gate), ``reason`` list of str (one log line),
#: ``accepted`` bool (used by the solve: accepted or re-admitted).
EdgeStatus = collections.namedtuple(
    "EdgeStatus", "verdict verdict_name chi2 paths paths_disagreeing reason accepted")


class Graph:
    """A pose graph and its solver state: one vfslam handle over an arena of its own.

    ``Graph(ids, edges, measurements, information, sensors=None, timestamps=None, gps=None,
    gps_local=None, max_nodes=None, max_edges=None, max_gps_fixes=None, **config)``

    * ``ids``: (n,) integer keyframe ids, added in this order (the first is the map frame's
      origin); None: the distinct ids of ``edges``, ascending (as a g2o file is loaded).
    * ``edges``: (m, 2) integer (from_id, to_id); ``measurements``: (m, 3) float (dx [m], dy [m],
      dtheta [rad]) of to_id in from_id's frame; ``information``: (m, 6) float upper triangle
      I11 I12 I13 I22 I23 I33 (or (m, 3, 3)).
    * ``sensors``: (m,) int (SENSORS values) or str names; None: io.h's rule, odometry between
      consecutive ids and loop_closure otherwise.
    * ``timestamps``: (n,) float seconds, default the row index.
    * ``gps``: (node_ids (k,), latlon_deg (k, 2), std_m (k,)) WGS84 fixes; ``gps_local``: the same
      with local (east, north) metres.  A graph takes one kind or the other.
    * ``max_*``: the arena's capacity; default exactly what is given (at least 1 node and 1 edge).
    * ``**config``: any vfslam_config field (see the module's docstring for enum values).

    All the arrays are copied into the arena; bad input raises an :class:`InputError` subclass.
    """

    def __init__(self, ids=None, edges=None, measurements=None, information=None, *,
                 sensors=None, timestamps=None, gps=None, gps_local=None, max_nodes=None,
                 max_edges=None, max_gps_fixes=None, **config):
        if edges is not None:
            edges = _int_array(edges, "edges", (-1, 2))
            if measurements is None or information is None:
                raise _bad("edges need measurements (m, 3) and information (m, 6)")
            m = edges.shape[0]
            measurements = _float_array(measurements, "measurements", (m, 3))
            information = _information(information, m)
            sensors = _sensors(sensors, m)
            if ids is None:
                ids = np.unique(edges)
        elif measurements is not None or information is not None or sensors is not None:
            raise _bad("measurements, information and sensors need edges")
        ids = None if ids is None else _int_array(ids, "ids", (-1,))
        if timestamps is not None:
            if ids is None:
                raise _bad("timestamps need ids")
            timestamps = _float_array(timestamps, "timestamps", (ids.shape[0],))
        fixes = []
        for arg, local in ((gps, False), (gps_local, True)):
            if arg is not None:
                try:
                    gid, pos, sd = arg
                except (TypeError, ValueError):
                    raise _bad("gps: a triple (node_ids, positions (k, 2), std_m (k,))") from None
                gid = _int_array(gid, "gps node ids", (-1,))
                k = gid.shape[0]
                fixes.append((gid, _float_array(pos, "gps positions", (k, 2)),
                              _float_array(sd, "gps std_m", (k,)), local))
        n = 0 if ids is None else ids.shape[0]
        m = 0 if edges is None else edges.shape[0]
        k = sum(f[0].shape[0] for f in fixes)
        self._h = _vfslam.Handle(_limit(max_nodes, n, "max_nodes"), _limit(max_edges, m, "max_edges"),
                                 _limit(max_gps_fixes, k, "max_gps_fixes"), config)
        self.report = None
        if ids is not None:
            self._h.add_keyframes(ids, timestamps)
        if edges is not None:
            self._h.add_edges(edges, measurements, information, sensors)
        for gid, pos, sd, local in fixes:
            self._h.add_gps_fixes(gid, pos, sd, local)

    @classmethod
    def from_file(cls, path, *, max_nodes=None, max_edges=None, max_gps_fixes=None, **config):
        """Read a g2o or TORO file (EDGE_SE2/VERTEX_SE2, EDGE2/VERTEX2, GPS_FIX, GPS_LOCAL lines;
        include/vfslam/io.h) through vfslam_file_scan (the arena's size) and vfslam_file_load:
        keyframes in ascending id order with the id as timestamp, then the edges in file order.
        ``report`` gets what the load counted.  A malformed line raises :class:`ParseError`
        ("file:line: reason")."""
        n, m, k = _vfslam.scan_file(path)
        g = cls(max_nodes=_limit(max_nodes, n, "max_nodes"), max_edges=_limit(max_edges, m, "max_edges"),
                max_gps_fixes=_limit(max_gps_fixes, k, "max_gps_fixes"), **config)
        g.report = g._h.load_file(path)
        return g

    # --- configuration -------------------------------------------------------------------
    def configure(self, **config):
        """Change vfslam_config fields (vfslam_set_config); the others keep their values.  A
        refused value raises :class:`InvalidArgument` and changes nothing; so does an
        outlier_max_paths or outlier_max_path_edges above what the arena was sized for (the
        defaults 12 and 64, or the constructor's wider ones)."""
        self._h.configure(config)

    @property
    def config(self):
        """The configuration in force, a dict of every vfslam_config field."""
        return self._h.get_config()

    @property
    def limits(self):
        """(max_nodes, max_edges, max_gps_fixes, arena_bytes) of this graph's arena."""
        return self._h.limits()

    # --- solving ---------------------------------------------------------------------------
    def solve(self, **config):
        """Solve the whole graph (vfslam_solve) without the GIL; keywords first change the
        configuration as :meth:`configure` does (and stay in force).  Returns the stats as a dict
        (vfslam_solve_stats: chi2_final, iterations, ms_total [ms], ... and a nested
        ``certificate`` dict).  On failure (:class:`SolveError` subclasses, e.g. RankDeficient) the
        previous poses stay readable."""
        if config:
            self._h.configure(config)
        return self._h.solve()

    def update(self):
        """Streaming (vfslam_update): solve if config ``policy`` asks for it now, warm-starting
        from the previous solution.  Returns the stats dict when it solved, else None."""
        return self._h.update()

    def solve_due(self):
        """Whether the policy asks for a solve now (vfslam_solve_due)."""
        return self._h.solve_due()

    # --- streaming input -----------------------------------------------------------------
    def add_keyframe(self, id, timestamp=0.0):
        """Add one keyframe (vfslam_add_keyframe); ``timestamp`` in seconds.  Until the next solve
        its pose is composed by odometry (source "propagated")."""
        self._h.add_keyframe(_scalar_id(id), _scalar(timestamp, "timestamp"))

    def add_edge(self, from_id, to_id, measurement, information, sensor=None):
        """Add one edge (vfslam_add_edge): ``measurement`` (dx [m], dy [m], dtheta [rad]) of
        to_id in from_id's frame, ``information`` the 6 upper-triangle entries (or a 3x3 matrix),
        ``sensor`` a SENSORS value or name (None: odometry between consecutive ids, else
        loop_closure)."""
        z = _float_array(measurement, "measurement", (3,))
        info = _information(np.asarray(information)[None], 1)[0]
        if sensor is None:
            s = -1
        elif isinstance(sensor, str):
            if sensor not in SENSORS:
                raise _bad("sensor: unknown sensor '%s' (one of %s)" % (sensor, ", ".join(SENSORS)))
            s = SENSORS.index(sensor)
        else:
            s = _scalar_id(sensor, "sensor")
            if not -2**31 <= s < 2**31:
                raise _bad("sensor: %d outside int32" % s)
            s = s if s >= 0 else 2**31 - 1  # negative: out of range for the library too
        self._h.add_edge(_scalar_id(from_id, "from_id"), _scalar_id(to_id, "to_id"),
                         z[0], z[1], z[2], tuple(info.tolist()), s)

    def add_gps(self, node_id, latitude_deg, longitude_deg, std_m):
        """Add a WGS84 fix (vfslam_add_gps): degrees, and its horizontal sigma in metres."""
        self._h.add_gps(_scalar_id(node_id, "node_id"), _scalar(latitude_deg, "latitude_deg"),
                        _scalar(longitude_deg, "longitude_deg"), _scalar(std_m, "std_m"), False)

    def add_gps_local(self, node_id, east_m, north_m, std_m):
        """Add a fix in local east/north metres (vfslam_add_gps_local)."""
        self._h.add_gps(_scalar_id(node_id, "node_id"), _scalar(east_m, "east_m"),
                        _scalar(north_m, "north_m"), _scalar(std_m, "std_m"), True)

    # --- read-back -----------------------------------------------------------------------
    @property
    def node_count(self):
        return self._h.counts()[0]

    @property
    def edge_count(self):
        return self._h.counts()[1]

    @property
    def gps_count(self):
        return self._h.counts()[2]

    def __len__(self):
        return self.node_count

    def _nodes(self):
        n = self.node_count
        ids, ts = np.empty(n, np.int64), np.empty(n, np.float64)
        self._h.read_nodes(ids, ts)
        return ids, ts

    @property
    def ids(self):
        """(n,) int64: the keyframe ids in the order added (the rows of poses())."""
        return self._nodes()[0]

    @property
    def timestamps(self):
        """(n,) float64 seconds, as given (files: the id)."""
        return self._nodes()[1]

    def poses(self, frame="map"):
        """(n, 3) float64 rows (x [m], y [m], theta [rad]) in the order of :attr:`ids`.
        ``frame="map"``: the map frame (first keyframe at the origin), NaN rows for nodes with no
        pose yet; ``frame="enu"``: GPS east/north metres, heading from east (needs a solve with
        GPS: :class:`NoSolution` or :class:`GpsDegenerate` otherwise)."""
        if frame not in ("map", "enu"):
            raise _bad("frame: 'map' or 'enu', not %r" % (frame,))
        out = np.empty((self.node_count, 3), np.float64)
        self._h.read_poses(out, None, frame == "enu")
        return out

    def sources(self):
        """(n,) int8: where each pose came from, values index SOURCES (0 none, 1 propagated by
        odometry since the last solve, 2 solved)."""
        n = self.node_count
        poses, src = np.empty((n, 3), np.float64), np.empty(n, np.int8)
        self._h.read_poses(poses, src, False)
        return src

    def pose(self, id):
        """(x, y, theta) of one node in the map frame (UnknownNode, NoSolution)."""
        return self._h.pose(_scalar_id(id))[:3]

    def pose_geodetic(self, id):
        """(latitude_deg, longitude_deg, heading_rad from east CCW) of one node (needs WGS84
        fixes and a GeographicLib build: NotAvailable otherwise)."""
        return self._h.pose_geodetic(_scalar_id(id))

    def edges(self):
        """The edges as added: (ids (m, 2) int64, measurements (m, 3), information (m, 6),
        sensors (m,) int32)."""
        m = self.edge_count
        out = (np.empty((m, 2), np.int64), np.empty((m, 3)), np.empty((m, 6)), np.empty(m, np.int32))
        self._h.read_edges(*out)
        return out

    def gps(self):
        """The GPS fixes as added: (node_ids (k,), is_local (k,) bool, latlon_deg (k, 2; NaN for
        local fixes), east_north_m (k, 2), std_m (k,))."""
        k = self.gps_count
        ids, loc = np.empty(k, np.int64), np.empty(k, np.int8)
        ll, en, sd = np.empty((k, 2)), np.empty((k, 2)), np.empty(k)
        self._h.read_gps(ids, loc, ll, en, sd)
        return ids, loc.astype(bool), ll, en, sd

    def edge_status(self):
        """The last solve's verdict on every edge (§6), as an :class:`EdgeStatus` of arrays."""
        m = self.edge_count
        v, c = np.empty(m, np.int8), np.empty(m, np.float64)
        p, d = np.empty(m, np.uint32), np.empty(m, np.uint32)
        reasons = self._h.read_edge_status(v, c, p, d)
        names = [VERDICTS[i] if 0 <= i < len(VERDICTS) else str(i) for i in v.tolist()]
        return EdgeStatus(v, names, c, p, d, reasons, (v == 1) | (v == 4))

    def chi2(self):
        """sum e' Omega e over every edge at the current poses (vfslam_chi2, g2o convention)."""
        return self._h.chi2()

    def certificate(self):
        """The last solve's certificate (vfslam_get_certificate) as a dict; verdict "certified",
        "refused", "undecided", or "not_run" when config certify is "off" (DESIGN.md
        "Certificate"); objective and lower_bound in SE-Sync's units of F, times in ms."""
        return self._h.certificate()

    def georef(self):
        """The map frame -> east/north similarity of the last solve with GPS (vfslam_get_georef):
        scale, rotation [rad], east, north [m], origin_lat_deg, origin_lon_deg."""
        return self._h.georef()

    def last_error(self):
        """vfslam_last_error(): the message of the last failure on this graph ("" after success)."""
        return self._h.last_error()

    # --- files -----------------------------------------------------------------------------
    def write_poses(self, path):
        """VERTEX_SE2 lines for every node with a pose, %.17g (vfslam_write_poses_g2o)."""
        self._h.write(path, 0)

    def write_g2o(self, path):
        """The whole graph as g2o, bit-exact on reload (vfslam_write_graph_g2o)."""
        self._h.write(path, 1)

    def write_tum(self, path):
        """The poses as a TUM trajectory for evo (vfslam_write_poses_tum)."""
        self._h.write(path, 2)

    def __repr__(self):
        n, m, k = self._h.counts()
        return "<vfslam.Graph: %d keyframes, %d edges, %d GPS fixes>" % (n, m, k)


class Simulation:
    """A graph from the project's simulator (include/vfslam/sim.h): a robot on a city street
    grid.  Arrays: ``ids`` (n,), ``truth`` (n, 3) true poses (x, y [m], theta [rad]) in the truth
    frame (east/north metres, keyframe 0 at the origin heading east), ``edges`` (m, 2),
    ``measurements`` (m, 3), ``information`` (m, 6), ``sensors`` (m,), ``edge_is_false`` (m,)
    bool (injected false loop closures), ``gps_ids`` (k,), ``gps_latlon`` (k, 2) degrees (NaN
    without GeographicLib), ``gps_east_north`` (k, 2) metres, ``gps_std_m`` (k,); ``config`` the
    simulator settings used."""

    def __init__(self, d):
        n = len(d["ids"]) // 8
        m = len(d["edges"]) // 16
        k = len(d["gps_ids"]) // 8
        self.config = d["config"]
        self.ids = np.frombuffer(d["ids"], np.int64)
        self.truth = np.frombuffer(d["truth"], np.float64).reshape(n, 3)
        self.edges = np.frombuffer(d["edges"], np.int64).reshape(m, 2)
        self.measurements = np.frombuffer(d["measurements"], np.float64).reshape(m, 3)
        self.information = np.frombuffer(d["information"], np.float64).reshape(m, 6)
        self.sensors = np.frombuffer(d["sensors"], np.int32)
        self.edge_is_false = np.frombuffer(d["edge_is_false"], np.uint8).astype(bool)
        self.gps_ids = np.frombuffer(d["gps_ids"], np.int64)
        self.gps_latlon = np.frombuffer(d["gps_latlon"], np.float64).reshape(k, 2)
        self.gps_east_north = np.frombuffer(d["gps_east_north"], np.float64).reshape(k, 2)
        self.gps_std_m = np.frombuffer(d["gps_std_m"], np.float64)

    def graph(self, with_gps=True, **kwargs):
        """A :class:`Graph` of this simulation (timestamps 0.1 s per keyframe, as
        vfslam_sim_feed); GPS as WGS84 fixes when they have a latitude, else local east/north."""
        gps = {}
        if with_gps and len(self.gps_ids):
            if np.isfinite(self.gps_latlon).all():
                gps["gps"] = (self.gps_ids, self.gps_latlon, self.gps_std_m)
            else:
                gps["gps_local"] = (self.gps_ids, self.gps_east_north, self.gps_std_m)
        return Graph(self.ids, self.edges, self.measurements, self.information,
                     sensors=self.sensors, timestamps=0.1 * np.arange(len(self.ids)), **gps,
                     **kwargs)


def simulate(**config):
    """Run the simulator (vfslam_sim_generate) with any vfslam_sim_config field as a keyword
    (keyframes=1000, seed=1, noise_free=0, gps_every=0, false_loop_fraction=0, ...; metres and
    radians).  Deterministic: the same keywords give the same graph on every machine."""
    return Simulation(_vfslam.simulate(**config))
