"""The paper's experiment (sec. IV, Fig. 4) and more: record sonar logs with
firmware_sim, replay each into the forward-model and the inverse-model
mapper, score both against the true world, tune on world A only, freeze,
test on the others. ``python -m sonarbridge.experiments --help``; the
metrics are defined in docs/evaluation.md."""
