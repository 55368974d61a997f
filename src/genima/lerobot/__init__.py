"""LeRobot interoperability: episode stores to and from LeRobotDataset v3 folders.

``genima export lerobot`` writes a LeRobotDataset (format v3.0) that LeRobot's own ``LeRobotDataset`` loads and
its policies train on; ``genima import lerobot`` brings one back into an episode store, a genima export exactly,
another lab's recording as a ``recorded_demos`` store for ``genima render calibration=...``. The layout
(:mod:`genima.lerobot.layout`) follows what ``lerobot`` 0.6 writes; the test that LeRobot reads it runs the real
library in an environment of its own (``scripts/lerobot_env.sh``).
"""
