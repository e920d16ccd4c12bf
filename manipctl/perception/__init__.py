"""Perception: simulated depth cameras (`camera`), grasp detection on point clouds (`detector`), and the
detection of a run (`pipeline`). These modules import MuJoCo and SciPy: import them where they are used."""
