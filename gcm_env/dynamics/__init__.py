"""Fleet motion models: the :class:`Dynamics` protocol and its implementations.

* :class:`~gcm_env.dynamics.kinematic3d.Kinematic3D` and
  :class:`~gcm_env.dynamics.kinematic3d.BatchedKinematic3D`: quadrotor flat outputs (numpy).
* ``gcm_env.dynamics.planar.PlanarDynamics``: ground robots on pymunk (imported on demand, so
  ``import gcm_env.dynamics`` does not load pymunk).
"""

from gcm_env.dynamics.base import Dynamics, check_action

__all__ = ["Dynamics", "check_action"]
