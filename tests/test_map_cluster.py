"""`--scheduler` of `gaitrun map`, `campaign fit-model` and `campaign suggest`: their cells on a Dask
cluster (the ``cluster`` extra) give what local processes give (the map's CSV; the fit, its overlay
and the suggested campaign file), to the bit.

A LocalCluster of two worker processes stands in for a lab's cluster: the tasks, the Body they
carry and the results cross process boundaries through Dask's own serialisation, as on a real one.
"""

from __future__ import annotations

import pytest
from test_model_fit import GAITS, _robot_file, _synthetic_campaign, fit_and_suggest

from gaitrun.cli import main

distributed = pytest.importorskip("distributed", reason="the cluster extra (pip install '.[cluster]') is not installed")


@pytest.fixture(scope="module")
def cluster():
    """One LocalCluster of two worker processes for the module (its start-up is the module's cost)."""
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                                  worker_dashboard_address=":0") as local:
        yield local


def _map(tmp_path, name: str, *extra: str) -> bytes:
    out = tmp_path / name
    assert main(["map", "hexapod", "--grid", "3", "--no-plot", "-o", str(out), *extra]) == 0
    return (out / "hexapod_map.csv").read_bytes()


def test_a_map_on_a_dask_cluster_is_the_local_map(cluster, tmp_path, capsys):
    on_cluster = _map(tmp_path, "dask", "--scheduler", cluster.scheduler_address)
    tasks = cluster.scheduler.task_prefixes["task"].state_counts  # Dask names maps._task's tasks "task"
    assert f"on the Dask cluster at {cluster.scheduler_address}" in capsys.readouterr().out
    assert tasks["memory"] == 5  # the 9 cells, 2 a task, were computed by the cluster's workers, not here
    assert on_cluster == _map(tmp_path, "local", "--jobs", "1") == _map(tmp_path, "pool", "--jobs", "2")
    assert len(on_cluster.splitlines()) == 1 + 9


def test_fit_model_and_suggest_on_a_dask_cluster_are_the_local_ones(cluster, tmp_path, capsys):
    """The model cells of `campaign fit-model` and `campaign suggest` computed by the cluster's workers
    give the fit, the overlay and the suggestion of --jobs 1, to the bit."""
    from gaitrun.tracking.model_fit import GRID

    folder = _synthetic_campaign(tmp_path, _robot_file(tmp_path, 1.0), repeats=1, cycles=4)
    on_cluster = fit_and_suggest(folder, capsys, "--scheduler", cluster.scheduler_address)
    cells = cluster.scheduler.task_prefixes["keyed"].state_counts  # Dask names executors._keyed's tasks "keyed"
    # every cell, on the cluster: fit-model's distinct gaits x grid values, suggest's 20 gaits x 3 grounds
    assert cells["memory"] == len(set(GAITS)) * GRID + 10 * 2 * 3
    assert on_cluster == fit_and_suggest(folder, capsys, "--jobs", "1")
