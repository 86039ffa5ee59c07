# BenchMARL task gcm/corridor: a straight corridor (ladder rung between Open and Academic).
env_id: gcm_env/Corridor-v1
max_steps: 1000
env_kwargs: {}
