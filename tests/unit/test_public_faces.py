"""What the bench reads of the firmware and the plant it reads through their public faces (no
reach into another package's private attributes)."""
import numpy as np

from hil.robot import build_robot
from hil.world import drop_world, get_world
from mcu_emulator.core import FOOT_COUNTS
from sim.posture import PosturePlant


def test_the_posture_plant_says_which_step_it_runs():
    assert PosturePlant(backend="numba").backend == "numba"
    assert PosturePlant().backend == "numpy"


def test_the_firmware_s_foot_registers_are_its_row_of_the_load_cell_array():
    world = get_world("test-public-faces", 1_000_000, 0)
    try:
        robot = build_robot(world, "posture_leg", seed=0)
        firmware = next(u.firmware for u in robot.mcus if u.foot_cells is not None)
        registers = firmware.foot_registers
        assert registers.shape == (4,)
        registers[:] = [1, 2, 3, 4]      # what the wiring writes, the control ISR reads
        rows = [r for r in range(firmware.arrays.FOOT.shape[0])
                if firmware.arrays.FOOT[r, FOOT_COUNTS].tolist() == [1, 2, 3, 4]]
        assert len(rows) == 1 and np.shares_memory(registers, firmware.arrays.FOOT)
    finally:
        drop_world("test-public-faces")
