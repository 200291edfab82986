"""The supervisor's watchdog: which silent stream a trial ends on, by arrival and by the messages' own stamps."""

from __future__ import annotations

from snake_bringup.liveness import silent_stream

T = 2.0  # liveness_timeout (s)
GAP = 0.5


def test_nothing_is_silent_while_both_streams_arrive() -> None:
    seen = {"status": 9.9, "motor": 9.95}
    assert silent_stream(seen, {"status": 5.0, "motor": 5.0}, 0.0, 10.0, T, GAP) is None


def test_one_stream_silent_while_the_other_flows_is_named() -> None:
    assert silent_stream({"status": 9.9, "motor": 7.5}, {"status": 9.0, "motor": 1.0}, 0.0, 10.0, T, GAP) == "motor"
    assert silent_stream({"status": 7.5, "motor": 9.9}, {"status": 1.0, "motor": 9.0}, 0.0, 10.0, T, GAP) == "status"


def test_a_stream_never_heard_counts_from_the_trial_start() -> None:
    assert silent_stream({"status": 9.9}, {"status": 3.0}, 7.0, 10.0, T, GAP) == "motor"
    assert silent_stream({"status": 9.9}, {"status": 3.0}, 8.5, 10.0, T, GAP) is None


def test_both_silent_the_one_stamped_older_stopped_first_whatever_arrived_last() -> None:
    """The CI case: the frozen controller's last statuses arrived after the twin's last motor states."""
    seen = {"status": 8.1, "motor": 7.9}  # arrival: motor went quiet first
    stamps = {"status": 3.40, "motor": 3.50}  # the twin stepped once more after the controller's last tick
    assert silent_stream(seen, stamps, 0.0, 10.0, T, GAP) == "status"
    # a hung twin: the controller ticked on its last /clock, after the twin's last 31 Hz motor state
    assert silent_stream({"status": 7.9, "motor": 8.1}, {"status": 3.50, "motor": 3.47}, 0.0, 10.0, T, GAP) == "motor"
    # equal stamps: the controller, which the lockstep twin waits on
    assert silent_stream(seen, {"status": 3.5, "motor": 3.5}, 0.0, 10.0, T, GAP) == "status"


def test_on_the_twin_a_clock_past_the_controllers_last_status_names_the_controller() -> None:
    """The CI case: a frozen controller's last status stamped after the twin's last 31 Hz motor state."""
    seen = {"status": 7.9, "motor": 7.9}
    stamps = {"status": 3.50, "motor": 3.47}
    # the twin stepped once more (its lockstep timeout) without publishing motor states: its clock moved on
    assert silent_stream(seen, stamps, 0.0, 10.0, T, GAP, clock=3.51) == "status"
    # a hung twin: its clock stands at the controller's last tick, its motor states are older
    assert silent_stream(seen, stamps, 0.0, 10.0, T, GAP, clock=3.50) == "motor"
    # on the robot (no clock) the stamps alone decide
    assert silent_stream(seen, stamps, 0.0, 10.0, T, GAP, clock=None) == "motor"
