# BenchMARL task gcm/randomforest: a new generated forest at every reset (no native vector env:
# GcmTorchEnv over gymnasium's SyncVectorEnv, every fleet its own map).
env_id: gcm_env/RandomForest-v1
max_steps: 2000
env_kwargs: {}
