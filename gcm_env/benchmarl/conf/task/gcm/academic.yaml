# BenchMARL task gcm/academic: two walls with narrow and wide openings. The start curriculum
# begins near the goal (difficulty 0); train/marl.py raises it over the run.
env_id: gcm_env/Academic-v1
max_steps: 1000
env_kwargs:
  curriculum: {difficulty: 0.0}
