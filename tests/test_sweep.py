"""Sweeps: the same table on any executor, resume after a kill, failures recorded."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

import pinadapt as pa
from pinadapt.study.sweep import expand, read_table, sweep

BASE = {"law": "combined", "T": 1.5}
GRID = {"gains.Gamma_1": [0.5, 2.0], "payload_mass": [10.0, 30.0]}


def _comparable(rows):
    """Rows without the wall time, NaN spelled "nan" so that equal tables compare equal."""
    return [
        {
            k: ("nan" if isinstance(v, float) and v != v else v)
            for k, v in r.items()
            if k != "wall_time"
        }
        for r in rows
    ]


@pytest.fixture(scope="module")
def one_process(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep1")
    sweep(BASE, grid=GRID, out=out, workers=1, progress=False)
    return read_table(out)


def test_one_and_two_processes_give_identical_tables(one_process, tmp_path):
    sweep(BASE, grid=GRID, out=tmp_path, workers=2, progress=False)
    two = read_table(tmp_path)
    assert len(one_process) == 4
    assert _comparable(two) == _comparable(one_process)
    assert [r["status"] for r in two] == ["ok"] * 4
    assert (tmp_path / "table.parquet").is_file()
    assert pa.results.Result.load(tmp_path / "runs" / two[0]["run_id"]).ok


def test_dask_local_cluster_gives_the_same_table(one_process, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        with distributed.Client(cluster) as client:
            sweep(BASE, grid=GRID, out=tmp_path, executor=client.get_executor(), progress=False)
    assert _comparable(read_table(tmp_path)) == _comparable(one_process)


def test_a_failing_run_is_recorded_and_the_sweep_goes_on(tmp_path):
    s = sweep(
        {"T": 1.0, "law": "direct"},
        grid={"gains.K_d": [4.0, -1.0]},
        out=tmp_path,
        workers=1,
        progress=False,
    )
    rows = {
        json.loads(r["gains.K_d"]) if isinstance(r["gains.K_d"], str) else r["gains.K_d"]: r
        for r in s.rows()
    }
    assert rows[4.0]["status"] == "ok"
    assert rows[-1.0]["status"] == "error"
    assert "GainError" in rows[-1.0]["message"]


def test_what_every_run_would_meet_is_an_error_before_the_runs(tmp_path):
    with pytest.raises(pa.UnknownNameError, match=r"unknown law 'no-such-law'"):
        sweep({"T": 1.0}, grid={"law": ["direct", "no-such-law"]}, out=tmp_path, progress=False)
    with pytest.raises(
        pa.UnknownNameError, match=r"gains \['Kd'\] are not options of law 'direct'"
    ):
        sweep({"T": 1.0, "law": "direct"}, grid={"gains.Kd": [1, 2]}, progress=False)
    assert not (tmp_path / "table").exists()  # no run started


def test_the_gains_every_law_takes_can_be_swept():
    """P_ll, P_cc, Gamma, mu, theta0 and payload_max are options of every law (not only of the
    law's own list); dt is a sweep key of its own."""
    s = sweep(
        {"T": 0.1, "law": "pd"},
        grid={"gains.P_ll": [5.0, 10.0], "gains.payload_max": [0.0]},
        progress=False,
    )
    assert [r["status"] for r in s.rows()] == ["ok", "ok"]
    with pytest.raises(pa.UnknownNameError, match=r"gains \['dt'\] are not options"):
        sweep({"T": 0.1, "law": "pd"}, grid={"gains.dt": [0.001]}, progress=False)


@pytest.mark.parametrize(
    ("grid", "samples", "message"),
    [
        ({"gains.K_d": 3}, None, r"grid 'gains.K_d' must be a list of values"),
        ({"gains.K_d": []}, None, r"grid 'gains.K_d' is empty"),
        (
            None,
            {"n": -2, "payload_mass": ("uniform", 1, 2)},
            r"samples n must be a whole number >= 0",
        ),
        (
            None,
            {"n": 3, "payload_mass": ("uniform", 5, 2)},
            r"uniform needs lo < hi, got lo = 5, hi = 2",
        ),
        (None, {"n": 3, "payload_mass": ("loguniform", 0, 2)}, r"loguniform needs lo > 0"),
        (None, {"n": 3, "payload_mass": ("normal", 1, -1)}, r"standard deviation >= 0"),
        (None, {"n": 3, "payload_mass": ("choice", [])}, r"choice takes one non-empty list"),
        (None, {"payload_mass": ("uniform", 1, 2)}, r"but n = 0"),
    ],
)
def test_bad_grids_and_samples_are_clear_errors(grid, samples, message):
    with pytest.raises(pa.ParameterError, match=message):
        expand({"law": "direct"}, grid=grid, samples=samples)


def test_samples_are_reproducible_run_by_run():
    spec = {
        "n": 5,
        "seed": 7,
        "payload_mass": ("uniform", 5.0, 40.0),
        "gains.K_d": ("loguniform", 0.5, 10.0),
    }
    five = expand({"law": "direct"}, samples=spec)
    ten = expand({"law": "direct"}, samples={**spec, "n": 10})
    assert [r["options"] for r in five] == [r["options"] for r in ten[:5]]
    masses = [r["options"]["payload_mass"] for r in ten]
    assert all(5.0 <= m <= 40.0 for m in masses) and len(set(masses)) == 10


def test_unknown_sweep_option_is_rejected():
    with pytest.raises(
        pa.UnknownNameError, match=r"unknown sweep option 'payload'.*'payload_mass'"
    ):
        expand(grid={"payload": [1, 2]})


SCRIPT = textwrap.dedent(
    """
    import os, sys
    from concurrent.futures import ThreadPoolExecutor
    import pinadapt.study.sweep as sw
    real = sw._write_row
    written = []
    def write_then_die(out, row):
        real(out, row)
        written.append(row)
        if len(written) == 3:
            os._exit(3)  # killed halfway: no cleanup, no final table
    sw._write_row = write_then_die
    with ThreadPoolExecutor(1) as pool:
        sw.sweep({"law": "direct", "T": 1.0}, grid={"gains.K_d": [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]},
                 out=sys.argv[1], executor=pool, progress=False)
    """
)


def test_killed_sweep_resumes_and_every_run_appears_once(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-c", SCRIPT, str(tmp_path)], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 3, proc.stderr
    assert len(read_table(tmp_path)) == 3 and not (tmp_path / "table.parquet").exists()
    s = sweep(
        {"law": "direct", "T": 1.0},
        grid={"gains.K_d": [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]},
        out=tmp_path,
        workers=1,
        progress=False,
    )
    assert len(s.new_rows) == 3  # only the three that had not finished
    rows = read_table(tmp_path)
    assert sorted(r["index"] for r in rows) == list(range(6))
    assert len({r["run_id"] for r in rows}) == 6


def test_sweep_cli_killed_by_a_signal_resumes(tmp_path):
    config = tmp_path / "sweep.toml"
    config.write_text(
        '[base]\nlaw = "direct"\nT = 2.0\n[grid]\n'
        '"gains.K_d" = [0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0, 5.5, 6.0]\n'
    )
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "pinadapt.cli",
            "sweep",
            str(config),
            "--out",
            str(out),
            "--jobs",
            "1",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    deadline = time.time() + 120
    while (
        time.time() < deadline
        and len(list((out / "table").glob("*.parquet")) if (out / "table").is_dir() else []) < 3
    ):
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    before = {r["run_id"] for r in read_table(out)}
    assert 3 <= len(before) < 12
    from pinadapt.cli import main

    assert main(["sweep", str(config), "--out", str(out), "--jobs", "2"]) == 0
    rows = read_table(out)
    assert len(rows) == 12 and len({r["run_id"] for r in rows}) == 12
    assert before <= {r["run_id"] for r in rows}
    assert Path(out / "table.parquet").is_file()


def test_the_bench_takes_a_loaded_robot_and_its_locked_joints(tmp_path):
    """bench() on a Robot (not only a name): its file and locked joints reach every run; an
    explicit unknown reaches every law."""
    from pinadapt.study.bench import bench

    robot = pa.load_robot("panda", lock_joints=["panda_finger_joint1", "panda_finger_joint2"])
    b = bench(
        robot,
        laws=["direct", "pd"],
        scenarios=["pickup"],
        seeds=1,
        T=1.5,
        unknown="panda_link7",
        out=tmp_path / "b",
        progress=False,
        jobs=1,
    )
    assert len(b.rows) == 2 and all(r["status"] == "ok" for r in b.rows)
    opts = [json.loads(r["options"]) for r in b.rows]
    assert all(set(o["lock"]) == {"panda_finger_joint1", "panda_finger_joint2"} for o in opts)
    assert all(o["unknown"] == "panda_link7" for o in opts)
    assert all(o["robot"].endswith(".urdf") for o in opts)
    with pytest.raises(pa.UnknownNameError, match="joint"):
        bench("panda", lock=["no_such_joint"], laws=["pd"], seeds=1, T=1.5, progress=False)
