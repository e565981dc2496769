"""The simulated cell: an axis worth calibrating, its environment and a triple-beam interferometer.

Everything is a pure function of the seed, the commands given and the clock, so a demo,
a training session or a test replays identically; emulators and ``sim`` drivers sit on top.
"""
