"""experiments/realtime_under_load.py reads each pass's pytest output into its record."""

from helpers import load_experiment

OUTPUT = """\
..
under load: 21.6 s simulated; the simulated time at most 4.3 ms behind the wall clock during the flight (61.0 ms over \
the vehicle's whole run, start-up included); 12 late iterations caught up, 0 failsafes, nice 0
.......
FAILED tests/test_deploy.py::test_link_lost_exits_nonzero_and_the_vehicle_counted_what_it_refused - AssertionError: x
1 failed, 8 passed, 590 deselected in 431.02s (0:07:11)
"""


def test_a_red_pass_is_counted_with_its_failures_and_the_measured_lag():
    script = load_experiment("realtime_under_load")
    record = script.summarise(OUTPUT, 1, 431.04, 1500)
    assert record["green"] is False and (record["passed"], record["failed"]) == (8, 1)
    assert record["failed_tests"] == [
        "tests/test_deploy.py::test_link_lost_exits_nonzero_and_the_vehicle_counted_what_it_refused"
    ]
    assert record["worst_lag_offboard_ms"] == 4.3 and record["late_iterations"] == 12
    green = script.summarise("9 passed, 590 deselected in 400.0s\n", 0, 400.0, 1500)
    assert green["green"] and green["passed"] == 9 and green["worst_lag_offboard_ms"] is None
    timed_out = script.summarise("", None, 1500.2, 1500)
    assert not timed_out["green"] and timed_out["summary_line"] == "timed out after 1500 s"


def test_append_refuses_a_record_of_another_commit(tmp_path, capsys):
    script = load_experiment("realtime_under_load")
    other = tmp_path / "record.json"
    other.write_text('{"commit": "0000000", "passes": []}')
    assert script.main(["--passes", "1", "--append", "--out", str(other)]) == 2
    assert "is from commit 0000000" in capsys.readouterr().err
    assert script.main(["--passes", "0", "--out", str(tmp_path / "x.json")]) == 2
