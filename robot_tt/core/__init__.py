"""The core: the numpy facts of the game that every layer above shares.

The ball and its flight (:mod:`~robot_tt.core.ball`, :mod:`~robot_tt.core.flight`),
contacts (:mod:`~robot_tt.core.contact`), the table and its cells
(:mod:`~robot_tt.core.geometry`), the laws (:mod:`~robot_tt.core.rules`), the
drag-free shots (:mod:`~robot_tt.core.ballistics`), the shots that reach a
target on the full model (:mod:`~robot_tt.core.shooting`) and the real ball
data (:mod:`~robot_tt.core.ball_data`). It imports no other layer of the project
and no simulator or robot library (numba compiles its hot loops).
"""
