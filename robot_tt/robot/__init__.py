"""The robot: everything that runs on the robot's own computer.

Kinematics and dynamics (:mod:`~robot_tt.robot.kinematics`, pinocchio), IK
(:mod:`~robot_tt.robot.ik`, a QP on OSQP), joint trajectories
(:mod:`~robot_tt.robot.planner`, Ruckig), strokes (:mod:`~robot_tt.robot.striking`),
the ball tracker (:mod:`~robot_tt.robot.tracking`, filterpy) and the torque
controller (:mod:`~robot_tt.robot.controller`). It builds on the core and the
strategy and never imports the simulator: it sees the world through
observations and answers with torques.
"""
