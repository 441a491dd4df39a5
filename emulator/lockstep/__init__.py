"""Nodes (MCUs, plant) in deterministic lockstep virtual time, as processes or in one process.

See docs/lockstep.md for the message formats and the failure rules.
"""

from emulator.lockstep.conductor import DEFAULT_QUANTUM_CYCLES, MODES, Conductor, Mode
from emulator.lockstep.node import Node, NodeFactory, NodeSpec, Peer, PeerFailure

__all__ = [
    "DEFAULT_QUANTUM_CYCLES",
    "MODES",
    "Conductor",
    "Mode",
    "Node",
    "NodeFactory",
    "NodeSpec",
    "Peer",
    "PeerFailure",
    "bench_roundtrip",
]


def bench_roundtrip(n: int = 2000, payload: int = 64) -> dict[str, dict[str, float]]:
    """Print the median round-trip cost in us (see :mod:`emulator.lockstep.bench`)."""
    from emulator.lockstep.bench import bench_roundtrip as run

    return run(n, payload)
