# `hls sweep` of docs/sweeps.md: is Case 2 robust to friction?
# Static (Fs) and Coulomb (Fc) friction on a grid for Case 1, Case 2 and the PID baseline,
# with the payload mass drawn on top; the 0.1 mm/s ramp of Fig. 12-15, where stick-slip shows.
#   hls sweep src/hls_bringup/config/sweep_friction_ramp.yaml --out runs/sweep_ramp
base: {case: case2, scenario: ramp}
grid:
  case: [case1, case2, pid]
  ballscrew_sim.friction.static_n: [80.0, 100.0, 125.0, 150.0, 175.0, 200.0]
  ballscrew_sim.friction.coulomb_n: [60.0, 70.0, 80.0]
random:
  samples: 10
  seed: 0
  ballscrew_sim.plant.mass_kg: {uniform: [0.35, 0.65]}
