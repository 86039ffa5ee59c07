# BenchMARL task gcm/open: 4 quadrotors, no obstacles (the ladder's sanity rung).
env_id: gcm_env/Open-v1
max_steps: 1000
env_kwargs: {}
