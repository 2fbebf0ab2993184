# Runs the example algorithm from its own package, beside the built-in SAC's registry.
name: hillclimb-example
tasks: [gym/Pendulum-v1]
algorithms:
  hillclimb: {noise_std: 0.3}
seeds: [0]
budget: 2000
eval: {interval: 1000, episodes: 3}
