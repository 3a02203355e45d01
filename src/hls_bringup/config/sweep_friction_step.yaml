# `hls sweep` of docs/sweeps.md: is Case 2 robust to friction?
# Static (Fs) and Coulomb (Fc) friction on a grid for Case 1, Case 2 and the PID baseline,
# with the payload mass drawn on top; the 1 mm step of the paper's Fig. 8-11.
#   hls sweep src/hls_bringup/config/sweep_friction_step.yaml --out runs/sweep_step
base: {case: case2, scenario: step}
grid:
  case: [case1, case2, pid]
  ballscrew_sim.friction.static_n: [80.0, 100.0, 125.0, 150.0, 175.0, 200.0]
  ballscrew_sim.friction.coulomb_n: [60.0, 70.0, 80.0]
random:
  samples: 10
  seed: 0
  ballscrew_sim.plant.mass_kg: {uniform: [0.35, 0.65]}
