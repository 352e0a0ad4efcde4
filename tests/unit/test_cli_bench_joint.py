"""``--joint`` on the in-process bench is checked against the robot it builds, and the error
names that robot's own joints (it said 'is the robot on the bus?' with biped15's list before)."""
from hil.cli import main


def test_a_joint_the_default_robot_lacks_names_its_joints(capsys):
    assert main(["bench", "step", "--joint", "LeftLeg_Knee", "--amplitude-deg", "5"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err
    assert "'LeftLeg_Knee' is not a joint of posture_leg" in err
    assert "its joints: LeftLeg_AnklePitch, LeftLeg_AnkleRoll (" in err and "--robot biped15" in err
    assert "on the bus" not in err


def test_an_unknown_joint_lists_the_named_robots_joints(capsys):
    assert main(["bench", "sweep", "--joint", "Knee", "--robot", "posture_leg"]) == 2
    err = capsys.readouterr().err
    assert "its joints: LeftLeg_AnklePitch, LeftLeg_AnkleRoll" in err and "RightLeg" not in err
