# BenchMARL task gcm/planar_warehouse: ground robots (pymunk, holonomic) in the warehouse.
env_id: gcm_env/PlanarWarehouse-v1
max_steps: 1000
env_kwargs: {}
