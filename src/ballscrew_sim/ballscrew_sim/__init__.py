"""Ball-screw table simulator: Eq. 1 of the paper with Tustin/Stribeck friction.

The numeric core (``kernel``, ``plant``, ``simulator``, ``openloop``, ``spectrum``,
``identification``) never imports ``rclpy``; only ``sim_node`` does. Nothing is imported
here; import the submodules you need, e.g.::

    from ballscrew_sim.plant import PlantParameters, BallscrewPlant
    from ballscrew_sim.openloop import simulate_open_loop
"""
