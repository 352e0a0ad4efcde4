"""A misspelt key anywhere in a robot file is refused with one line naming the file, the field and
the nearest valid key (a typo would otherwise leave the default in force without a word)."""
import subprocess
import sys
from pathlib import Path

import pytest

from hil.robot import robot_path

LEG = robot_path("posture_leg").read_text()


@pytest.mark.parametrize("good, bad, where, typo, nearest", [
    ("watchdog_ms = 50", "watchdg_ms = 50", "mcu[0]", "watchdg_ms", "watchdog_ms"),
    ("step_us = 1000", "step_uss = 1000", "plant", "step_uss", "step_us"),
    ("supply_v = 24.0", "suply_v = 24.0", "mcu[0]", "suply_v", "supply_v"),
    ("roll_ratio = 0.64", "rol_ratio = 0.64", "mcu[0].differential[0]", "rol_ratio", "roll_ratio"),
    ('backend = "numba"', 'backnd = "numba"', "plant", "backnd", "backend"),
    ("tunables = { position_kp = 200.0,", "tunables = { position_kpp = 200.0,",
     "mcu[0].channel[0].tunables", "position_kpp", "position_kp"),
    ("[actuator.ankle.gearbox]\nratio = 2.0", "[actuator.ankle.gearbox]\nratoi = 2.0",
     "actuator.ankle.gearbox", "ratoi", "ratio"),
    ('name = "posture_leg"', 'name = "posture_leg"\ndescriptoin = "x"', "", "descriptoin", "description"),
    ('plant_joint = "ankle_pitch"', 'plant_jiont = "ankle_pitch"', "mcu[0].channel[0]", "plant_jiont",
     "plant_joint"),
])
def test_a_misspelt_key_names_the_file_the_field_and_the_nearest_key(tmp_path, good, bad, where, typo, nearest):
    from hil.robot import load_robot_spec
    assert good in LEG
    path = tmp_path / "typo_leg.toml"
    path.write_text(LEG.replace(good, bad, 1))
    with pytest.raises(ValueError) as info:
        load_robot_spec(path)
    message = str(info.value)
    assert "\n" not in message and "__init__" not in message
    assert message.startswith(f"typo_leg.toml: {where}"), message
    assert f"unknown field {typo!r}; did you mean {nearest!r}?" in message


def test_the_cli_refuses_a_misspelt_robot_file_with_one_line_and_exit_2(tmp_path):
    path = tmp_path / "typo_leg.toml"
    path.write_text(LEG.replace("watchdog_ms = 50", "watchdg_ms = 50", 1))
    proc = subprocess.run([sys.executable, "-m", "hil", "bench", "status", "--robot", str(path),
                           "--duration", "0.01"], capture_output=True, text=True, timeout=300,
                          cwd=Path(__file__).parents[2])
    assert proc.returncode == 2
    assert proc.stdout == ""
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr
    assert "typo_leg.toml: mcu[0]: unknown field 'watchdg_ms'; did you mean 'watchdog_ms'?" in lines[0]
