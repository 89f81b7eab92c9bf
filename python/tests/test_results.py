import json

import pytest

import simrun


def test_committed_results_load_with_their_rates(repo):
    path = repo / "results" / "table6" / "depth255.json"
    r = simrun.load_results(path)
    raw = json.loads(path.read_text())
    assert r["method"] == raw["method"] == "depth255"
    assert r.rates() == {run["map"]: run["summary"]["collision_rate"] for run in raw["runs"]}
    flights = r.flights()
    assert len(flights) == sum(run["summary"]["flights"] for run in raw["runs"])
    collided = sum(f["outcome"] == "collision" for f in flights)
    assert collided == sum(run["summary"]["collisions"] for run in raw["runs"])
    assert "depth255" in r.table() and "depth255" in simrun.table(r)


def test_results_as_a_data_frame(repo):
    pd = pytest.importorskip("pandas")
    df = simrun.load_results(repo / "results" / "table6" / "depth255.json", frame=True)
    assert isinstance(df, pd.DataFrame)
    rates = df.groupby("map")["outcome"].apply(lambda s: (s == "collision").mean())
    r = simrun.load_results(repo / "results" / "table6" / "depth255.json").rates()
    for m, v in rates.items():
        assert v == pytest.approx(r[m])


def test_bad_result_files_are_errors_naming_the_file(tmp_path):
    torn = tmp_path / "torn.json"
    torn.write_text('{"simrun_version": "0.1.0", "runs": [')
    with pytest.raises(ValueError, match="torn.json"):
        simrun.load_results(torn)
    with pytest.raises(ValueError, match="missing.json"):
        simrun.load_results(tmp_path / "missing.json")


def test_outcomes_count_every_flight_once(repo):
    r = simrun.load_results(repo / "results" / "table6" / "depth255.json")
    flights = r.flights()
    for m, o in r.outcomes().items():
        mine = [f for f in flights if f["map"] == m]
        n = len(mine)
        assert o["success"] == pytest.approx(sum(f["outcome"] == "reached" for f in mine) / n)
        assert o["collision"] == pytest.approx(sum(f["outcome"] == "collision" for f in mine) / n)
        assert o["timeout"] == pytest.approx(sum(f["outcome"] == "timeout" for f in mine) / n)
        assert o["success"] + o["failure"] == pytest.approx(1.0)
        assert o["failure"] == pytest.approx(o["collision"] + o["timeout"])
        # Written before route completion was recorded.
        assert o["completion"] is None


def test_the_maps_are_those_of_the_committed_table6_runs(repo):
    # One map list, the embedded world files' (simrun_maps::MAPS), seen from Python.
    raw = json.loads((repo / "results" / "table6" / "depth255.json").read_text())
    assert simrun.maps() == [run["map"] for run in raw["runs"]]
