# Hardware classes of the MRR joint modules (SI units). A module type (module_types.yaml) names
# its class with `module_class`. What depends on the hardware, not on where the module sits in
# an arm, is given here once: the rating, the reflected rotor inertia, the driver's nominal
# friction and the load of the standalone module bench. The drivers (mrr_model.modules), the
# emulated firmware and the sim (mrr_sim) all read it. Values the thesis does not give are
# marked "assumption".
large:                      # the 150 N*m base joint module (thesis 2.2.2, Fig. 2-6)
  rated_torque: 150.0       # N*m, max output torque (thesis 2.2.2)
  rotor_inertia: 0.20       # kg*m^2, motor inertia reflected to the output, J_m (assumption)
  bench_load_inertia: 1.5   # kg*m^2, link + load on the standalone bench, J_l (assumption)
  # The driver's nominal friction (its belief, never the sim's truth): the measured breakaway
  # torques of Table 2-1 (36.3 / 36.2 N*m) as static friction, Coulomb at 92 % of it, generic
  # Stribeck velocity and viscous terms (assumption).
  nominal_friction:
    positive: {coulomb: 33.4, static: 36.3, stribeck_velocity: 0.02, viscous: 5.0}
    negative: {coulomb: 33.3, static: 36.2, stribeck_velocity: 0.02, viscous: 5.0}
mrr2:                       # the compact MRR2 joint module of the arm of Fig. 6-1
  # The thesis gives no rating. 40 N*m: the elbow sees about 13 N*m of gravity + 17 N*m of pull
  # at full reach (5.4.1 loads), and the rating must exceed the 19.6 N*m friction with room for
  # its compensation (assumption).
  rated_torque: 40.0
  rotor_inertia: 0.05       # kg*m^2, J_m (assumption)
  bench_load_inertia: 0.3   # kg*m^2, J_l (assumption)
  nominal_friction:         # Table 6-1 breakaway 15.0 / 19.6 N*m, as for `large`
    positive: {coulomb: 13.8, static: 15.0, stribeck_velocity: 0.02, viscous: 1.5}
    negative: {coulomb: 18.0, static: 19.6, stribeck_velocity: 0.02, viscous: 1.5}
