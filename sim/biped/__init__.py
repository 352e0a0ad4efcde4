"""The 15-DOF MuJoCo biped (seed paper, Table 1) behind the plant interface of ``sim.posture``.

    from sim.biped import BipedParams, BipedPlant, JointPDGains, pd_torques, stand, push_test
"""

from sim.biped.params import (CORNER_NAMES, FOOT_NAMES, JOINT_NAMES, N_JOINTS, BipedParams,
                              standing_pose_rad)
from sim.biped.pd import JointPDGains, pd_torques
from sim.biped.plant import BipedPlant
from sim.biped.scenarios import PushResult, StandResult, push_test, stand

__all__ = ["BipedParams", "BipedPlant", "CORNER_NAMES", "FOOT_NAMES", "JOINT_NAMES", "JointPDGains",
           "N_JOINTS", "PushResult", "StandResult", "pd_torques", "push_test", "stand",
           "standing_pose_rad"]
