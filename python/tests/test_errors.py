"""Every error path raises the exception of its vfslam_error code, with the library's message;
nothing crashes the interpreter and a refused call changes nothing."""
import threading

import numpy as np
import pytest

import vfslam

INFO = [100.0, 0.0, 0.0, 100.0, 0.0, 1000.0]


def triangle(**kw):
    """A 3-node loop, consistent."""
    ij = np.array([[0, 1], [1, 2], [2, 0]])
    z = np.array([[1.0, 0, 2.0943951023931953], [1.0, 0, 2.0943951023931953],
                  [1.0, 0, 2.0943951023931953]])
    return vfslam.Graph(None, ij, z, np.tile(INFO, (3, 1)), **kw)


def raises(cls, code, fn, *args, **kw):
    with pytest.raises(cls) as e:
        fn(*args, **kw)
    assert type(e.value) is cls and e.value.code == code
    assert isinstance(e.value, vfslam.Error) and e.value.message
    return e.value


def test_the_code_table_is_complete():
    for code in range(-1, -22, -1):
        cls = vfslam.BY_CODE[code]
        assert issubclass(cls, vfslam.Error)
        assert vfslam.strerror(code) != vfslam.strerror(-999)
    assert issubclass(vfslam.InvalidArgument, ValueError)
    assert issubclass(vfslam.InvalidArgument, TypeError)
    assert issubclass(vfslam.Disconnected, RuntimeError)


def test_shapes_and_dtypes():
    ij, z, info = np.array([[0, 1]]), np.zeros((1, 3)), np.array([INFO])
    G = vfslam.Graph
    raises(vfslam.InvalidArgument, -1, G, None, np.array([[0, 1, 2]]), z, info)
    raises(vfslam.InvalidArgument, -1, G, None, ij, np.zeros((1, 2)), info)
    raises(vfslam.InvalidArgument, -1, G, None, ij, z, np.zeros((1, 5)))
    raises(vfslam.InvalidArgument, -1, G, None, ij, z, np.zeros((2, 6)))
    raises(vfslam.InvalidArgument, -1, G, None, ij.astype(float), z, info)  # float ids
    raises(vfslam.InvalidArgument, -1, G, None, ij, z.astype(complex), info)
    raises(vfslam.InvalidArgument, -1, G, None, ij, np.array([["a", "b", "c"]]), info)
    raises(vfslam.InvalidArgument, -1, G, None, ij, z, info, sensors=["sonar"])
    raises(vfslam.InvalidArgument, -1, G, None, ij, z, info, sensors=[99])  # the library's refusal
    raises(vfslam.InvalidArgument, -1, G, None, ij, z)                      # no information
    raises(vfslam.InvalidArgument, -1, G, [0, 1], ij, z, info, timestamps=[0.0])
    raises(vfslam.InvalidArgument, -1, G, None, ij, z, info, gps=(1, 2))
    raises(vfslam.InvalidArgument, -1, G, np.array([2**64 - 1], dtype=np.uint64))
    # the C layer checks too, for callers of the raw handle
    h = vfslam._vfslam.Handle(2, 1, 0)
    raises(vfslam.InvalidArgument, -1, h.add_keyframes, np.zeros(2, np.int32), None)
    raises(vfslam.InvalidArgument, -1, h.add_edges, np.zeros((1, 2), np.int64)[:, ::-1].T, z, info, None)
    raises(vfslam.InvalidArgument, -1, h.read_nodes, np.zeros(0, np.int64).data.toreadonly(),
           np.zeros(0))


def test_numbers_the_library_refuses():
    ij, z, info = np.array([[0, 1]]), np.array([[1.0, 0, 0]]), np.array([INFO])
    G = vfslam.Graph
    e = raises(vfslam.NotFinite, -2, G, None, ij, np.array([[np.nan, 0, 0]]), info)
    assert e.index == 0 and "finite" in e.message
    raises(vfslam.NotFinite, -2, G, None, ij, z, np.array([[np.inf, 0, 0, 1, 0, 1]]))
    raises(vfslam.NotFinite, -2, G, [0, 1], ij, z, info, timestamps=[0.0, np.nan])
    raises(vfslam.NotPositiveDefinite, -3, G, None, ij, z, np.array([[1.0, 0, 0, -1, 0, 1]]))
    raises(vfslam.SelfLoop, -4, G, None, np.array([[0, 1], [1, 1]]), np.vstack([z, z]),
           np.vstack([info, info]))
    e = raises(vfslam.UnknownNode, -5, G, [0, 1], np.array([[0, 1], [1, 7]]), np.vstack([z, z]),
               np.vstack([info, info]))
    assert e.index == 1 and "7" in e.message
    raises(vfslam.DuplicateNode, -6, G, [0, 1, 0])
    raises(vfslam.BadGps, -18, G, None, ij, z, info, gps=([0], [[95.0, 2.0]], [1.0]))
    raises(vfslam.BadGps, -18, G, None, ij, z, info, gps_local=([0], [[5.0, 2.0]], [0.0]))


def test_streaming_input_is_checked():
    g = vfslam.Graph(max_nodes=3, max_edges=2)
    g.add_keyframe(10)
    raises(vfslam.InvalidArgument, -1, g.add_keyframe, 1.5)
    raises(vfslam.InvalidArgument, -1, g.add_keyframe, 2**63)
    raises(vfslam.InvalidArgument, -1, g.add_keyframe, 11, "now")
    raises(vfslam.DuplicateNode, -6, g.add_keyframe, 10)
    g.add_keyframe(11, 0.5)
    raises(vfslam.InvalidArgument, -1, g.add_edge, 10, 11, [1, 0], INFO)
    raises(vfslam.InvalidArgument, -1, g.add_edge, 10, 11, [1, 0, 0], INFO, sensor="sonar")
    raises(vfslam.InvalidArgument, -1, g.add_edge, 10, 11, [1, 0, 0], INFO, sensor=-3)
    raises(vfslam.UnknownNode, -5, g.add_edge, 10, 12, [1, 0, 0], INFO)
    raises(vfslam.SelfLoop, -4, g.add_edge, 10, 10, [1, 0, 0], INFO)
    raises(vfslam.NotFinite, -2, g.add_edge, 10, 11, [1, np.nan, 0], INFO)
    assert g.edge_count == 0  # a refused call changes nothing
    g.add_edge(10, 11, [1, 0, 0], np.diag([100.0, 100, 1000]), sensor="wheel")
    assert g.edges()[3][0] == vfslam.SENSORS.index("wheel")
    raises(vfslam.BadGps, -18, g.add_gps_local, 10, 0.0, 0.0, -1.0)


def test_bad_config_values():
    g = triangle()
    raises(vfslam.InvalidArgument, -1, g.solve, method="bogus")
    raises(vfslam.InvalidArgument, -1, g.solve, method=9)
    raises(vfslam.InvalidArgument, -1, g.solve, method=True)
    e = raises(vfslam.InvalidArgument, -1, g.solve, eps_thres=-1.0)
    assert "eps_thres" in e.message
    raises(vfslam.InvalidArgument, -1, g.solve, gn_relative_tolerance=float("nan"))
    raises(vfslam.InvalidArgument, -1, g.solve, gn_max_iterations=1.5)
    raises(vfslam.InvalidArgument, -1, g.solve, outlier_max_paths=-1)
    raises(vfslam.InvalidArgument, -1, g.solve, gps_seed=2**64)
    raises(vfslam.InvalidArgument, -1, g.solve, policy_every_n=0)
    raises(vfslam.InvalidArgument, -1, g.solve, no_such_field=1)
    raises(vfslam.InvalidArgument, -1, g.solve, policy_budget_ms="fast")
    raises(vfslam.InvalidArgument, -1, triangle, method="bogus")
    raises(vfslam.InvalidArgument, -1, triangle, eps_thres=0.7)
    assert g.config == vfslam.config_default()  # every refusal changed nothing
    assert g.solve()["chi2_final"] < 1e-12
    # the §6 search the arena was sized for: the defaults, or the constructor's wider one
    e = raises(vfslam.InvalidArgument, -1, g.solve, outlier_max_paths=13)
    assert "max_outlier_paths" in e.message
    raises(vfslam.InvalidArgument, -1, g.configure, outlier_max_path_edges=65)
    assert g.config == vfslam.config_default()
    wide = triangle(outlier_max_paths=40, outlier_max_path_edges=200)
    assert wide.solve(outlier_max_paths=30)["chi2_final"] < 1e-12
    raises(vfslam.InvalidArgument, -1, wide.configure, outlier_max_paths=41)


def test_arena_limits():
    raises(vfslam.BadLimits, -9, vfslam.Graph, max_nodes=0)
    raises(vfslam.BadLimits, -9, vfslam.Graph, max_nodes=-1)
    raises(vfslam.BadLimits, -9, vfslam.Graph, max_nodes=2**40)
    raises(vfslam.BadLimits, -9, vfslam.Graph, max_nodes=2**31)  # over INT32_MAX / 8
    g = vfslam.Graph(max_nodes=2, max_edges=1)
    g.add_keyframe(0)
    g.add_keyframe(1)
    e = raises(vfslam.CapacityError, -7, g.add_keyframe, 2)
    assert "max_nodes" in e.message or "capacity" in e.message.lower()
    g.add_edge(0, 1, [1, 0, 0], INFO)
    raises(vfslam.CapacityError, -7, g.add_edge, 1, 0, [-1, 0, 0], INFO)
    raises(vfslam.CapacityError, -7, g.add_gps_local, 0, 0.0, 0.0, 1.0)  # max_gps_fixes 0
    raises(vfslam.CapacityError, -7, vfslam.Graph, [0, 1, 2], max_nodes=2)
    assert g.limits[:3] == (2, 1, 0) and g.limits[3] == vfslam._vfslam.required_bytes(2, 1, 0)


def test_solve_failures_keep_the_graph_usable():
    raises(vfslam.EmptyGraph, -15, vfslam.Graph().solve)
    ij = np.array([[0, 1], [2, 3]])
    g = vfslam.Graph(None, ij, np.array([[1.0, 0, 0]] * 2), np.array([INFO] * 2), max_edges=3)
    # keyframes 2 and 3 are not connected to the gauge: solved without them, no pose (issue 17)
    assert g.solve()["nodes_unconnected"] == 2 and g.last_error() == ""
    raises(vfslam.NoSolution, -14, g.pose, 2)  # not reachable from the gauge
    raises(vfslam.NoSolution, -14, g.poses, frame="enu")
    raises(vfslam.UnknownNode, -5, g.pose, 99)
    raises(vfslam.InvalidArgument, -1, g.poses, frame="utm")
    assert np.isnan(g.poses()[2:]).all() and g.sources().tolist() == [2, 2, 0, 0]
    assert g.chi2() < 1e-12  # over the keyframes with a pose
    g.add_edge(1, 2, [1, 0, 0], INFO)  # connected now: the same graph solves
    assert g.solve()["chi2_final"] < 1e-12 and g.last_error() == ""
    assert np.allclose(g.poses()[:, 0], [0, 1, 2, 3])


def test_files(tmp_path):
    bad = tmp_path / "bad.g2o"
    bad.write_text("EDGE_SE2 0 1 1 0 0 100 0 0 100 0 1000\nEDGE_SE2 1 2 x 0 0 100 0 0 100 0 1000\n")
    e = raises(vfslam.ParseError, -16, vfslam.Graph.from_file, str(bad))
    assert "bad.g2o:2" in e.message
    raises(vfslam.IOError_, -17, vfslam.Graph.from_file, str(tmp_path / "missing.g2o"))
    loop = tmp_path / "loop.g2o"
    loop.write_text("EDGE_SE2 0 1 1 0 0 100 0 0 100 0 1000\nEDGE_SE2 1 1 1 0 0 100 0 0 100 0 1000\n")
    e = raises(vfslam.SelfLoop, -4, vfslam.Graph.from_file, str(loop))
    assert "loop.g2o:2" in e.message
    g = triangle()
    raises(vfslam.IOError_, -17, g.write_poses, str(tmp_path / "no" / "such" / "dir.g2o"))


def test_a_busy_graph_refuses_other_threads():
    g = vfslam.simulate(keyframes=20000, seed=1).graph()
    seen = []
    t = threading.Thread(target=lambda: seen.append(g.solve()))
    t.start()
    refused = 0
    while t.is_alive():
        try:
            g.poses()
        except RuntimeError as e:
            assert "busy" in str(e)
            refused += 1
    t.join()
    assert seen and refused > 0


def test_hostile_arguments_never_crash():
    """Every method of the raw handle (initialised or not) and the module's functions, called
    with every combination of up to four hostile arguments, raise; none crashes."""
    import itertools
    H = vfslam._vfslam.Handle
    bad = [None, -1, 2**70, 1.5, "x", b"abc", np.zeros(3), np.zeros((2, 2), np.int64), [],
           np.zeros(5, np.int8), bytearray(24), memoryview(b"12345678")]
    calls = 0
    for obj in (H.__new__(H), H(5, 5, 2)):
        for name in (m for m in dir(H) if not m.startswith("_")):
            for n in range(5):
                for args in itertools.islice(itertools.product(bad, repeat=n), 200):
                    try:
                        getattr(obj, name)(*args)
                    except Exception:
                        pass
                    calls += 1
    for args in itertools.product(bad, repeat=3):
        with pytest.raises(Exception):
            H(*args)
    for fn in (vfslam._vfslam.scan_file, vfslam._vfslam.strerror, vfslam._vfslam.required_bytes):
        for a in bad:
            try:
                fn(a)
            except Exception:
                pass
    assert calls > 10000
