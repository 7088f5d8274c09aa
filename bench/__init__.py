"""graspbench: offline simulated grasp trials in MuJoCo."""

from bench.sim.gl_backend import choose_gl_backend

choose_gl_backend()  # must run before the first `import mujoco` anywhere in the process

__version__ = "0.1.0"
