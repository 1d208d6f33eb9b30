"""A run as a distributed system: the launcher, the supervisor of the nodes, the collector that
drives rounds and membership, the nodes bound to a bus, and one ``AgentSpec`` per unit."""
