"""The application: the ``robot-tt`` command and its plots, the composition root
that wires the core, the strategy, the robot and the simulator together."""
