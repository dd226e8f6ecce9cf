# The vehicle YAML for YOUR car: only what the DPM's physics layers, the controller and the training
# driver need.  Pass it to `dpm-ros train --vehicle` (m, Iz, lf, lr, Fz split go into the model file) and
# name it in your interface file (`external.vehicle`) so the controller's steering bounds and the
# maneuver driver follow it.  Entries are {value, source} (write down where each number comes from) or
# bare numbers.  These example values are the test suite's toy simulator (test/external/toy_simulator.py).
chassis:
  mass:             {value: 1450.0, source: "toy simulator: mass"}            # [kg] with driver
  yaw_inertia:      {value: 2300.0, source: "toy simulator: yaw_inertia"}     # [kg m²]
  wheelbase:        {value: 2.60,   source: "toy simulator: lf + lr"}         # [m]
  cg_to_front_axle: {value: 1.10,   source: "toy simulator: lf"}              # [m]
  # front_load_share: {value: 0.58, source: "axle scales"}   # optional static Fz split; default lr / wheelbase
  # gravity: 9.81                                              # optional
  # cg_height: {value: 0.55, source: "..."}   # optional [m]; only the DPM option load_transfer needs it
# transmission:                               # optional; only the DPM option combined_slip: ellipse needs these
#   awd_front_share: {value: 0.0, source: "rear-wheel drive"}   # front share of drive force, 0..1
# brakes:
#   front_share: {value: 0.65, source: "..."}                    # front share of brake force, 0..1
steering:
  max_angle:        {value: 0.55,   source: "toy simulator: steer_max"}       # road-wheel angle bound [rad]
  max_rate:         {value: 0.80,   source: "toy simulator: steer_rate"}      # [rad/s]
