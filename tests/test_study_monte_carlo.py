"""Monte Carlo through a real Dask scheduler gives the same results as a local run."""

import json

import pytest

pytest.importorskip("dask.distributed", reason="dask[distributed] is not installed")

from studies import monte_carlo as mc  # noqa: E402

# distributed's own sockets and dashboard port, not ours.
pytestmark = pytest.mark.filterwarnings("ignore::ResourceWarning",
                                        "ignore:Port 8787 is already in use:UserWarning")


def _strip(results):
    return [{k: v for k, v in r.items() if k != "time_s"} for r in results]


def test_scheduler_run_equals_local_run(tmp_path):
    from dask.distributed import LocalCluster

    sc = mc.Scenario(runs=2, seed=5)  # one run per worker process
    local = mc.run_all(sc, workers=1)
    # A real scheduler with two worker processes on loopback, used through --scheduler.
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        code = mc.main(["--runs", "2", "--seed", "5", "--scheduler", cluster.scheduler_address,
                        "--out", str(tmp_path)])
    assert code == 0
    remote = json.loads((tmp_path / "summary.json").read_text())["results"]
    assert _strip(remote) == json.loads(json.dumps(_strip(local)))  # same JSON values
    assert all(r["error"] is None for r in local)


def test_runs_are_seeded_per_run_not_per_worker():
    sc = mc.Scenario(runs=4, seed=9)
    a = mc.one_run(2, sc.seed, mc.asdict(sc))
    b = mc.one_run(2, sc.seed, mc.asdict(sc))
    a.pop("time_s"), b.pop("time_s")
    assert a == b


def test_a_refusal_is_counted_apart_from_a_failure():
    """A run the workbench declines to design (AssumptionError) is a refusal, not a failure,
    and stability is also given over the runs that produced a loop."""
    base = {"noise": 0.05, "duration_s": 100.0, "pole_error_rad_s": 1e-3, "bias_error": 1e-3,
            "compliance_error": 0.01}
    results = [
        {**base, "error": None, "stable": True, "certified": True, "steady_rms_relative": [0.01]},
        {**base, "error": None, "stable": False, "certified": False},
        {**base, "error": "AssumptionError: the compliance cannot be trusted: ...",
         "stable": False, "certified": False},
        {**base, "error": "NumericalError: no stabilizing solution", "stable": False,
         "certified": False},
    ]
    st = mc._stats(results)
    assert (st["runs"], st["refused"], st["failed"]) == (4, 1, 1)
    assert st["stable_share"] == 0.25 and st["stable_share_designed"] == 0.5
    assert st["certified_share"] == 0.25 and st["tracking_within_3pct_share"] == 1.0
