"""The drive chain of a control period, for the timed-bus robot and the batched twin alike.

``DriveChain`` holds the period's packed arrays (``hil.robot.kernels``: K, W, WI, WB, BF, BB), the
actuator bank's buffers and the ADC noise stream, and ``period`` runs one control period of
every firmware row it serves: the pots and thermal flags into the registers, the control ISRs,
then ``current_loop_divider`` electrical sub-steps (bank, current-sense ADC, current ISRs) in one
compiled call (``hil.robot.kernels.hardware_period``); a sub-step that needs the bank's scalar path
(bridge trip, lockout, shutdown) is done here and the compiled call resumes after it.

Bank slot k is channel ``slot_ch[k]`` of firmware row ``slot_row[k]``: the timed-bus robot's
slots are its channels (one row per MCU), a twin's are the channels of every robot of the batch.
"""
from __future__ import annotations

import numpy as np

from hil.robot import kernels

NOISE_BLOCK = 8192             # Gaussian samples drawn per refill (one seeded Generator)


class DriveChain:
    """The bank ``bank`` (an ``ActuatorBank``, its state ``bank_state``) behind firmware rows."""

    def __init__(self, bank, bank_state, supply_v, slot_row, slot_ch, divider: int, period_ns: int,
                 rng: np.random.Generator) -> None:
        from pdu_model import AdcParams, CurrentSenseParams, PotentiometerParams
        self.bank = bank
        n = self.n = bank.n
        self.rng = rng
        self.pot = PotentiometerParams()
        self.pot_adc = AdcParams()
        self.sense = CurrentSenseParams()
        self.divider = divider
        self.period_ns = period_ns
        self.sub_ns = period_ns // divider
        self.sub_s = self.sub_ns * 1e-9
        p, adc, sense = self.pot, self.pot_adc, self.sense.adc
        self.K = np.array([p.angle_at_mid_rad, p.electrical_travel_rad, p.linearity_error_fraction,
                           p.reference_v, adc.lsb_v, adc.reference_v, adc.inl_lsb,
                           float(adc.full_scale_code), adc.noise_lsb_rms, sense.lsb_v, sense.reference_v,
                           sense.inl_lsb, float(sense.full_scale_code), sense.noise_lsb_rms,
                           self.sense.sense_resistor_ohm, self.sub_s])
        assert self.K.shape == (kernels.K_ROWS,)
        self.W = np.zeros((kernels.W_ROWS, n))
        self.WI = np.zeros((kernels.WI_ROWS, n), np.int64)
        self.WB = np.zeros((kernels.WB_ROWS, n), bool)
        self.W[kernels.W_SUPPLY_V] = supply_v
        self.W[kernels.W_THERMAL_FLAG_C] = bank.thermal_flag_c
        self.W[kernels.W_POT_FAULT_COUNTS] = -1.0     # no pot fault injected (Robot.inject_pot_counts)
        self.WB[kernels.WB_BRAKE] = True
        self.WI[kernels.WI_SLOT_ROW] = slot_row
        self.WI[kernels.WI_SLOT_CH] = slot_ch
        self.WI[kernels.WI_PARAM_COL] = bank.param_columns
        self._views()
        self.BF = np.array([bank_state.motor_current_a, bank_state.junction_temperature_c,
                            bank_state.case_temperature_c, bank_state.overcurrent_off_remaining_s,
                            bank_state.stick_anchor_m], float)
        self.BB = np.array([bank_state.thermal_shutdown, bank_state.undervoltage_lockout], bool)
        self.bank_state = self._state_views(bank_state.overcurrent_trip_count)
        self.buf, self.bbuf = bank.new_buffers()
        self._noise = np.empty((0, n))
        self._noise_row = 0

    def _views(self) -> None:
        W, WI, WB = self.W, self.WI, self.WB
        self.supply_v = W[kernels.W_SUPPLY_V]
        self.pot_fault_counts = W[kernels.W_POT_FAULT_COUNTS]
        self.slot_angles, self.volts = W[kernels.W_ANGLE], W[kernels.W_VOLTS]
        self.q, self.qd, self.duty, self.tau_q = W[kernels.W_Q], W[kernels.W_QD], W[kernels.W_DUTY], W[kernels.W_TAU]
        self.dir, self.brake = WB[kernels.WB_DIR], WB[kernels.WB_BRAKE]
        self.codes = WI[kernels.WI_CODES]              # current-sense ADC register (10 kHz)
        self.pot_codes = WI[kernels.WI_POT_CODES]      # pot ADC register (1 kHz)
        self.slot_row, self.slot_ch = WI[kernels.WI_SLOT_ROW], WI[kernels.WI_SLOT_CH]

    def _state_views(self, trip_count):
        """A ``BankState`` whose fields are views of BF and BB (the compiled period's state)."""
        from pdu_model.bank import BankState
        return BankState(
            motor_current_a=self.BF[kernels.BF_CURRENT], junction_temperature_c=self.BF[kernels.BF_JUNCTION],
            case_temperature_c=self.BF[kernels.BF_CASE], thermal_shutdown=self.BB[kernels.BB_SHUTDOWN],
            undervoltage_lockout=self.BB[kernels.BB_UVLO],
            overcurrent_off_remaining_s=self.BF[kernels.BF_OC_OFF],
            overcurrent_trip_count=trip_count, stick_anchor_m=self.BF[kernels.BF_ANCHOR])

    def select(self, slots: np.ndarray, bank, slot_row: np.ndarray) -> None:
        """Keep bank slots ``slots`` (in that order) on the cut-down ``bank``; they now sit on
        firmware rows ``slot_row``. The noise stream goes on from a fresh block."""
        self.bank = bank
        self.n = bank.n
        self.W, self.WI, self.WB, self.BF, self.BB = (np.ascontiguousarray(a[:, slots])
                                                      for a in (self.W, self.WI, self.WB, self.BF, self.BB))
        self.WI[kernels.WI_SLOT_ROW] = slot_row
        self.WI[kernels.WI_PARAM_COL] = bank.param_columns
        self._views()
        self.bank_state = self._state_views(np.ascontiguousarray(self.bank_state.overcurrent_trip_count[slots]))
        self.buf, self.bbuf = (np.ascontiguousarray(a[:, slots]) for a in (self.buf, self.bbuf))
        self._noise = np.empty((0, self.n))
        self._noise_row = 0

    def noise_rows(self, k: int) -> np.ndarray:
        """k rows of standard normal noise (one per ADC sampling), drawn in blocks."""
        if self._noise_row + k > self._noise.shape[0]:
            self._noise = self.rng.standard_normal((max(NOISE_BLOCK // self.n, k), self.n))
            self._noise_row = 0
        rows = self._noise[self._noise_row:self._noise_row + k]
        self._noise_row += k
        return rows

    def period(self, t_ns: int, thermal_on: bool, arrays, pot_noise: np.ndarray, on_reports) -> np.ndarray:
        """One control period of the rows of ``arrays`` (``mcu_emulator.core.FirmwareArrays``) at
        ``t_ns``, the slots' angles, q and q' set; ``pot_noise`` one standard normal per slot.
        ``on_reports(t_ns)`` makes the transitions of rows whose control ISR reported a fault
        (the faces, or ``core.apply_reports``). Returns the sub-step mean actuator torques."""
        from hil.robot.kernels import adc_codes_into, current_isrs, drive_period, hardware_period, read_registers
        F, I, RF, RI = arrays.F, arrays.I, arrays.RF, arrays.RI
        bank, buf, bbuf, tau = self.bank, self.buf, self.bbuf, self.tau_q
        K, W, WI, WB, BF, BB = self.K, self.W, self.WI, self.WB, self.BF, self.BB
        tau[:] = 0.0
        noise = self.noise_rows(self.divider)
        P, S = bank.packed_params, bank.substep_constants
        j = hardware_period(t_ns, thermal_on, self.divider, K, W, WI, WB, BF, BB, P, S, buf, bbuf,
                            pot_noise, noise, F, I, RF, RI, arrays.KX, arrays.KY, arrays.FOOT, arrays.FSM)
        if j < self.divider:
            noise_lsb = noise * K[kernels.K_SENSE_NOISE_LSB]
        if j < 0:                           # a fault reported: the transitions first
            on_reports(t_ns)
            j = drive_period(0, self.divider, K, W, WI, WB, BF, BB, P, S, buf, bbuf, noise_lsb, F, I, RF,
                             RI)
        while j < self.divider:             # sub-step j needs the bank's scalar path (trip, lockout, shutdown)
            slot_row, slot_ch = self.slot_row, self.slot_ch
            read_registers(slot_row, slot_ch, I, self.duty, self.dir, self.brake)
            bank.step_inplace(self.bank_state, self.duty, self.dir, self.brake, self.supply_v, self.q,
                              self.qd, self.sub_s, buf, bbuf)
            tau += buf[11]
            np.multiply(buf[7], self.sense.sense_resistor_ohm, out=self.volts)
            adc = self.sense.adc
            adc_codes_into(self.volts, noise_lsb[j], adc.lsb_v, adc.reference_v, adc.inl_lsb,
                           float(adc.full_scale_code), self.codes)
            current_isrs(self.codes, slot_row, slot_ch, F, I, RF, RI)
            j = drive_period(j + 1, self.divider, K, W, WI, WB, BF, BB, P, S, buf, bbuf, noise_lsb, F, I,
                             RF, RI)
        tau *= 1.0 / self.divider
        return tau

    def warm_up(self) -> None:
        """Compile (or load from numba's cache) every kernel of the period on scratch copies."""
        from hil.robot.kernels import adc_codes_into, current_isrs, drive_period, hardware_period, read_registers
        from mcu_emulator.core import DT_CURRENT_S, DT_S, N_CHANNELS, TEMP_V_PER_C, FirmwareArrays
        n = self.n
        fa = FirmwareArrays(1, n, 2)          # scratch firmware: one row, not operational
        fa.RI[N_CHANNELS] = n
        fa.RF[DT_S] = fa.RF[DT_CURRENT_S] = self.sub_s
        fa.RF[TEMP_V_PER_C] = 0.01
        F, I, RF, RI = fa.F, fa.I, fa.RF, fa.RI
        K, W, WI, WB, BF, BB = (a.copy() for a in (self.K, self.W, self.WI, self.WB, self.BF, self.BB))
        WI[kernels.WI_SLOT_ROW] = 0              # every slot in the scratch row 0
        WI[kernels.WI_SLOT_CH] = np.arange(n)
        buf, bbuf = self.bank.new_buffers()
        adc_codes_into(W[0], W[0], 1.0, 5.0, 0.0, 4095.0, WI[0])
        read_registers(WI[2], WI[3], I, W[0], WB[0], WB[1])
        current_isrs(WI[0], WI[2], WI[3], F, I, RF, RI)
        state = self.bank.initial_state()
        self.bank.step_inplace(state, W[5], WB[0], WB[1], W[2], W[3], W[4], self.sub_s, buf, bbuf)
        noise = np.zeros((1, n))
        P, S = self.bank.packed_params, self.bank.substep_constants
        drive_period(0, 1, K, W, WI, WB, BF, BB, P, S, buf, bbuf, noise, F, I, RF, RI)
        hardware_period(0, True, 1, K, W, WI, WB, BF, BB, P, S, buf, bbuf, noise[0], noise, F, I, RF, RI,
                        fa.KX, fa.KY, fa.FOOT, fa.FSM)
