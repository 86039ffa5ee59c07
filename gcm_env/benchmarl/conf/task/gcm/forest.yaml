# BenchMARL task gcm/forest: the 20 x 20 x 5 m forest.
env_id: gcm_env/Forest-v1
max_steps: 2000
env_kwargs: {}
