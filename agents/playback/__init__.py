"""Vehicle tracking over time: the engine seam with its in-process engine, the epoch tracker,
odometry, and the Zenoh agent with its wire messages."""
