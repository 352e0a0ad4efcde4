"""The paper's strain-gauge foot sensor (§3.2, eq. 9-10, Fig. 6) and the corner load cells.

- ``cylinder``: a ~20 mm aluminium cylinder with three gauges at 120°, the physical forward model
  (Fz, Mx, My) -> strains -> ADC counts, and the analytic T of eq. 10.
- ``bridge``: quarter bridge, amplifier, ADC with noise.
- ``calibration``: least-squares affine T with residuals and condition number; CSV I/O.
- ``lowpass``: Butterworth low-pass.
- ``support``: centre of pressure and the ZMP support-polygon check from four corner forces.
- ``load_cells``: four corner load cells, forces -> counts and the firmware's counts -> newtons.
- ``step``: the Fig. 6 validation step.
"""
from .bridge import BridgeChainParams, bridge_v_from_counts, counts_from_bridge_v, quarter_bridge_v
from .calibration import (
    CSV_COLUMNS,
    Calibration,
    CalibrationFit,
    analytic_calibration_counts,
    dead_weight_loads,
    fit_calibration,
    make_calibration_data,
    read_calibration_csv,
    write_calibration_csv,
)
from .cylinder import (
    CylinderSensorParams,
    analytic_transform_strain,
    compressive_strains,
    eq10_shape_matrix,
    nominal_strain_from_counts,
    sensor_counts,
)
from .load_cells import (
    LoadCellArray,
    LoadCellCalibration,
    LoadCellParams,
    fit_load_cell_calibration,
    load_cell_counts,
    nominal_load_cell_calibration,
)
from .lowpass import LowPassParams, LowPassState, lowpass, lowpass_initial_state, lowpass_step
from .step import StepParams, StepResult, simulate_step, step_loads, vertical_force_bw
from .support import (
    FootGeometryParams,
    SupportCheck,
    centre_of_pressure,
    foot_wrench,
    polygon_margin_m,
    zmp_support_check,
)

__all__ = [name for name in dir() if not name.startswith("_")]
