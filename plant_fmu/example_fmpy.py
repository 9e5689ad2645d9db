"""Drive the AUV plant FMU from a plain fmpy co-simulation loop (no project code needed at run time).

    auv-fmu build --fmi 2 -o AUVPlant.fmu
    python example_fmpy.py AUVPlant.fmu
"""

import sys

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

path = sys.argv[1] if len(sys.argv) > 1 else "AUVPlant.fmu"
md = read_model_description(path)
vr = {v.name: v.valueReference for v in md.modelVariables}
fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier,
                instanceName="auv")
fmu.instantiate()
fmu.setupExperiment(startTime=0.0)
fmu.setReal([vr["u0"], vr["z0"]], [1.5, 10.0])  # parameters / initial state: before initialization
fmu.enterInitializationMode()
fmu.exitInitializationMode()

inputs = [vr[n] for n in ("tau_u", "tau_q", "tau_r", "current_n", "current_e", "current_d")]
outputs = [vr[n] for n in ("x", "y", "z", "theta", "psi", "u", "v", "w", "q", "r")]
t, dt = 0.0, 0.01
while t < 20.0 - 1e-9:
    fmu.setReal(inputs, [100.0, 0.0, 20.0, 0.2, 0.0, 0.0])  # surge force, yaw moment, 0.2 m/s current north
    fmu.doStep(t, dt)
    t += dt
x, y, z, theta, psi, u, v, w, q, r = fmu.getReal(outputs)
print(f"t={t:.2f} s  x={x:.3f} y={y:.3f} z={z:.3f} m  psi={psi:.3f} rad  u={u:.3f} m/s")
fmu.terminate()
fmu.freeInstance()
