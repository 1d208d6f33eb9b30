"""Agents on a message bus: the ``Bus`` (Zenoh or in memory), the wire format, what an agent is
told (``AgentSpec``), what it knows of its neighbours, receive-side impairments, and the runtime."""
