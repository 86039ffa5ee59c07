# BenchMARL task gcm/randomforest: a new generated forest at every reset (no native vector env:
# the PettingZoo path, one fleet per env, batched by BenchMARL's SerialEnv).
env_id: gcm_env/RandomForest-v1
max_steps: 2000
env_kwargs: {}
