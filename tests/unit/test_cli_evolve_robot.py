"""``hil evolve --robot``: only with the driven plant, and only for a robot the GA has a task for;
otherwise one line naming what is wrong, exit 2, before anything is evaluated."""
from types import SimpleNamespace

import pytest

from controllers.driven import driven_task
from hil.cli import main


@pytest.mark.parametrize("argv, says", [
    (["--robot", "biped15"], "robot: --robot biped15 needs --plant driven"),
    (["--robot", "biped15", "--plant", "ideal"], "robot: --robot biped15 needs --plant driven"),
    (["--robot", "biped15_fd", "--plant", "driven"], "robot biped15_fd: the GA has no task for it"),
    (["--robot", "biped15", "--plant", "driven", "--sensors", "forces+ankle"],
     "sensors: the biped task on robot biped15 reads the corner forces only"),
    (["--robot", "no_such_robot", "--plant", "driven"], "no_such_robot"),
])
def test_bad_robot_choices_end_in_one_line(argv, says, capsys, tmp_path):
    out = tmp_path / "run"
    assert main(["evolve", *argv, "--population", "2", "--generations", "1", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and says in err[0], err
    assert not out.exists()


def test_a_plant_kind_without_a_task_is_named():
    cart = SimpleNamespace(name="cart_pole", plant=SimpleNamespace(kind="cart"), traffic_ms={})
    factory = SimpleNamespace(spec=lambda robot: cart)
    with pytest.raises(ValueError, match=r"^robot cart_pole: the GA has no task for a 'cart' plant"):
        driven_task("cart_pole.toml", factory)


def test_the_robot_files_name_their_tasks():
    import hil  # noqa: F401  (registers the twin)
    assert driven_task("posture_leg") == "posture"
    assert driven_task("biped15") == "biped"
