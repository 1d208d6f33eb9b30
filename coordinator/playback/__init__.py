"""Vehicular V2V/V2I playback over time: the scenario format, trajectories and SUMO FCD traces,
the medium's epoch loop, the Zenoh engine, and the files a playback leaves behind."""
