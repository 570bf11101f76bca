# Robust tuning of the PID gains on two wearers with +/-30 % uncertainty in inertia,
# friction and gravity (8 plants); 8 held-out plants from the same distributions judge
# the result. tune_ntsm.yaml is the same study for the NTSM: same plants, same budget.
scenarios: [dummy, subject1]
laws: [pid]
duration: 12.0
samples:
  n: 4
  seed: 11
  plant.inertia: {relative: 0.3}
  plant.coulomb: {relative: 0.3}
  plant.gravity: {relative: 0.3}
held_out: {n: 4, seed: 12}
budget: 48
