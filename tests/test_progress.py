"""The scripts' progress bar and its one adapter from on_progress(done, total) reports."""

import io

from drake_inspect.cli.progress import CountProgress


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_the_bar_is_drawn_from_the_first_unit_done_and_ends_with_one_line():
    stream = Terminal()
    with CountProgress("seeds", stream) as dut:
        dut(0, 3)
        assert stream.getvalue() == ""  # nothing before the first unit (an error may still come)
        dut(1, 3)
        assert stream.getvalue().startswith("\rseeds: [##########") and " 1/3 " in stream.getvalue()
        dut(3, 3)
    lines = stream.getvalue().split("\r")
    assert lines[-1].startswith("seeds: [" + "#" * 30 + "] 3/3 ") and lines[-1].endswith("\n")
    assert stream.getvalue().count("\n") == 1


def test_off_a_terminal_only_the_final_line_and_nothing_for_a_run_stopped_before_its_first_unit():
    stream = io.StringIO()
    with CountProgress("feasibility mesh", stream) as dut:
        for done in range(5):
            dut(done, 4)
    assert stream.getvalue().count("\n") == 1 and stream.getvalue().startswith("feasibility mesh: [")
    assert " 4/4 " in stream.getvalue()
    stopped = io.StringIO()
    with CountProgress("Monte Carlo seeds", stopped) as dut:
        dut(0, 100)
    assert stopped.getvalue() == ""
    nothing_to_do = io.StringIO()
    with CountProgress("Monte Carlo seeds", nothing_to_do) as dut:
        dut(0, 0)
    assert nothing_to_do.getvalue() == "" and dut.bar is None
