"""Solving from Python: exact recovery of a noise-free simulated city by every method, every
config field as a keyword, the stats dict (with the certificate's keys), per-edge verdicts."""
import numpy as np
import pytest

import vfslam
from conftest import pose_gap


@pytest.fixture(scope="module")
def city():
    return vfslam.simulate(keyframes=600, seed=3, noise_free=1)


@pytest.mark.parametrize("method", ["seed", "decoupled", "full"])
def test_noise_free_city_recovered_exactly(city, method):
    g = city.graph()
    st = g.solve(method=method)
    assert st["method"] == method and st["nodes"] == 600 and st["edges"] == len(city.edges)
    assert np.array_equal(g.ids, city.ids)
    # the truth frame and the map frame coincide: keyframe 0 at the origin heading east
    assert pose_gap(g.poses(), city.truth) < 1e-8
    assert (g.sources() == vfslam.SOURCES.index("solved")).all()
    assert g.chi2() < 1e-12


def test_noisy_city_full_beats_linear_and_rejects_false_closures():
    sim = vfslam.simulate(keyframes=800, seed=5, false_loop_fraction=0.2)
    g = sim.graph()
    st = g.solve()
    assert st["chi2_final"] <= st["chi2_linear"]
    es = g.edge_status()
    assert len(es.reason) == len(sim.edges) and all(isinstance(r, str) and r for r in es.reason)
    assert es.verdict.dtype == np.int8 and es.chi2.shape == (len(sim.edges),)
    rejected = ~es.accepted
    assert rejected.sum() == st["edges_rejected"]
    # every false closure is rejected (§6), and what is rejected is mostly false
    assert rejected[sim.edge_is_false].all()
    assert set(es.verdict_name) <= set(vfslam.VERDICTS)


def test_every_config_field_is_a_keyword(city):
    g = city.graph()
    cfg = vfslam.config_default()
    assert tuple(cfg) == vfslam.CONFIG_FIELDS and len(cfg) == 24
    g.configure(**cfg)  # every field, by name, with its default value
    assert g.config == cfg
    changed = dict(method="decoupled", weighting="scalar", linear_solver="qr", eps_thres=1e-8,
                   gn_max_iterations=7, gn_relative_tolerance=1e-5, outliers="keep",
                   outlier_sigma2_low=0.02, outlier_sigma2_high=0.2, outlier_iqr_k=2.0,
                   outlier_chi2_reject=20.0, outlier_max_paths=10, outlier_max_path_edges=50,
                   gps_eps_m=2.0, gps_ratio_max=9.0, gps_cross_draws=5, gps_cross_triangles=3,
                   gps_seed=2**64 - 1, policy="every_n_keyframes", policy_every_n=3,
                   policy_budget_ms=5.0, certify="check", certify_eta=1e-9, certify_escapes=2)
    assert set(changed) == set(cfg)
    g.solve(**changed)
    assert g.config == changed
    g.configure(method=2, policy=0, certify=0)  # the C enum values are accepted too
    assert (g.config["method"], g.config["policy"], g.config["certify"]) == ("full", "on_demand", "off")


def test_stats_dict_and_certificate_keys(city):
    g = city.graph(certify="restart")
    st = g.solve()
    keys = {"method", "nodes", "edges", "gps_fixes", "chi2_linear", "chi2_final", "scale",
            "iterations", "ms_linear", "ms_polish", "ms_total", "qr_nnz_r", "qr_nnz_v", "qr_bytes",
            "solve_bytes_predicted", "nodes_unconnected",
            "edges_rejected", "edges_readmitted", "warm_start", "georeferenced", "ms_outliers",
            "ms_certify", "certificate"}
    assert set(st) == keys
    cert_keys = {"verdict", "objective", "lower_bound", "relative_gap", "lambda_min", "eta",
                 "eta_relative", "rounding", "gradient_norm", "refine_iterations", "escapes",
                 "escaped", "objective_first", "ms_refine", "ms_check", "ms_escape", "chi2_restart"}
    assert set(st["certificate"]) == cert_keys
    # the (noise-free) simulated city's map is certified globally optimal: F ~ 0, and no map
    # below ~0; the handle's copy agrees
    c = st["certificate"]
    assert c["verdict"] == "certified"
    assert c["objective"] < 1e-16 and -1e-6 < c["lower_bound"] <= c["objective"]
    assert c["chi2_restart"] >= 0.0 and st["chi2_final"] <= c["chi2_restart"] * (1 + 1e-12)
    assert set(g.certificate()) == cert_keys
    assert g.certificate()["objective"] == c["objective"]
    for bad in ("maybe", 7, -1, 1.5):
        with pytest.raises(vfslam.InvalidArgument):
            g.configure(certify=bad)
    assert g.config["certify"] == "restart"


def test_gps_georeferences(tmp_path):
    sim = vfslam.simulate(keyframes=400, seed=2, gps_every=20)
    g = sim.graph()
    st = g.solve()
    assert st["georeferenced"] and st["gps_fixes"] == len(sim.gps_ids) > 0
    enu = g.poses(frame="enu")
    # east/north about the first fix, so the truth frame (east/north about keyframe 0) shifted:
    # within a few GPS sigmas of it after that shift
    d = enu[:, :2] - sim.truth[:, :2]
    first = np.searchsorted(sim.ids, sim.gps_ids[0])
    assert np.abs(d.mean(0) + sim.truth[first, :2]).max() < 3.0
    assert np.sqrt(((d - d.mean(0)) ** 2).sum(1).mean()) < 3.0
    assert set(g.georef()) == {"scale", "rotation", "east", "north", "origin_lat_deg", "origin_lon_deg"}
