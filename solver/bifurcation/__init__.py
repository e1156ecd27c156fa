"""The dynamics' structure in the frame that turns with the motor: steady states (relative
equilibria), their spectra, Hopf points, periodic orbits and their continuation."""
