# BenchMARL task gcm/wall_gap: one wall with a wide gap (ladder rung before Academic).
env_id: gcm_env/WallGap-v1
max_steps: 1000
env_kwargs: {}
