"""Figures: of sweep cubes (sweep.py) and of single runs (rod.py: snapshots, angles, animations)."""
