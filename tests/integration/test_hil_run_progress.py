"""``hil run`` tells a waiting person what it is doing, on stderr (stdout is the result, pinned
elsewhere byte for byte): one line per stage, and one every few seconds of wall time."""
import io

from hil.cli import main


def test_hil_run_says_each_stage_on_stderr_and_keeps_stdout_the_result(capsys):
    assert main(["run", "--duration", "1"]) == 0
    captured = capsys.readouterr()
    err = captured.err.splitlines()
    assert err[0].startswith("hil run: building posture_leg")
    assert any(line.startswith("hil run: running 1 s simulated") for line in err)
    assert any("now the same controller on the ideal plant" in line for line in err)
    assert not any(line.startswith("hil run: building") for line in captured.out.splitlines())
    assert captured.out.startswith("hil run: ctrnn controller")


def test_a_line_every_few_seconds_of_wall_time_when_not_on_a_terminal():
    from hil.cli.run import _Progress
    stream = io.StringIO()
    progress = _Progress(3.0, every_s=0.0, stream=stream)
    progress.start_run()
    for _ in range(3):
        progress.advance(1.0)
    progress.close()
    lines = stream.getvalue().splitlines()
    assert lines[0] == "hil run: running 3 s simulated (a line every 0 s of wall time)"
    assert [line.split(",")[0] for line in lines[1:]] == ["hil run: 1.0/3 s simulated", "hil run: 2.0/3 s simulated"]
