# Robustness of the paper's gains: four wearers, both laws, +/-30 % uncertainty in inertia,
# friction and gravity, random human disturbance torque and encoder jitter; the scenarios'
# own assistive and resistive efforts stay in. 4 scenarios x 2 laws x 125 draws = 1000 runs.
scenarios: [dummy, subject1, subject2, subject3]
laws: [ntsm, pid]
duration: 20.0
samples:
  n: 125
  seed: 1
  plant.inertia: {relative: 0.3}
  plant.coulomb: {relative: 0.3}
  plant.gravity: {relative: 0.3}
  human.disturbance.constant: {uniform: [-1.0, 1.0]}
  human.noise.std: {uniform: [0.0, 0.5]}
  encoder.noise_std: {uniform: [0.0, 0.002]}
