"""MuJoCo Panda task suite: scene, tasks, scripted experts, perturbations, gymnasium-style environment.

Importing this package sets the headless GL defaults (``MUJOCO_GL=egl``) before anything imports MuJoCo.
"""

from genima.gl import setup_gl

setup_gl()
