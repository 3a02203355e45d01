# The walk-through's commissioning file (docs/commissioning.md): the template's datasheet
# values and guesses, the simulated drive standing in for the machine.
axis:
  plant: {torque_constant_n_m_per_a: 0.34, screw_constant_m_per_rad: 6.37e-4}
  drive: {plugin: simulated, params_file: docs/examples/resonant_table.yaml}
commission:
  clock: drive
