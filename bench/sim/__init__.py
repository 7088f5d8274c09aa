"""Everything that touches MuJoCo: scenes, caches of compiled models and settled scenes, rendering, observations, videos, robots and the trial."""
