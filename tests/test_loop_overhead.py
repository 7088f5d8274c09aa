from bench.measure.loop_overhead import measure
from bench.sim.trial import compiled


def test_the_loop_is_timed_inside_the_run_and_set_against_the_replay():
    """One trial: the compiled loop's calls are timed (some time, less than the run's wall), the replay
    beside it ran, and the ratios are the ones those times give."""
    doc = measure("floating", limit=1, poses=1, repeats=1)
    (run,) = doc["runs"]
    assert min(doc["replays_s"]) > 0
    if compiled.library() is None:  # no compiler: trials take the Python loop, and no C call is timed
        assert run["loop_s"] == 0 and doc["fastest_wall_vs_its_loop"] is None
        return
    assert 0 < run["loop_s"] < run["wall_s"]
    assert doc["fastest_wall_vs_its_loop"] > 1
