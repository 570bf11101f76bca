# Robust tuning of the NTSM gains on two wearers with +/-30 % uncertainty in inertia,
# friction and gravity (8 plants); 8 held-out plants from the same distributions judge
# the result. tune_pid.yaml is the same study for the PID: same plants, same budget.
scenarios: [dummy, subject1]
laws: [ntsm]
duration: 12.0
samples:
  n: 4
  seed: 11
  plant.inertia: {relative: 0.3}
  plant.coulomb: {relative: 0.3}
  plant.gravity: {relative: 0.3}
held_out: {n: 4, seed: 12}
budget: 48
