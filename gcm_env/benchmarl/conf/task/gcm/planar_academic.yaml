# BenchMARL task gcm/planar_academic: ground robots (pymunk, holonomic) on the academic plan.
env_id: gcm_env/PlanarAcademic-v1
max_steps: 1000
env_kwargs: {}
