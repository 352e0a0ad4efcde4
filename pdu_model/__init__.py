"""Power drive unit and actuator physics: LMD18200 H-bridge, DC motor, gearbox, lead screw,
linkage, differential pair, potentiometer/ADC. Pure numpy models: Params, State, step."""
