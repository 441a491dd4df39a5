"""Node KIND name -> factory, as dotted-path strings imported lazily.

A child process receives only a KIND name and looks it up here, so nothing arriving over a socket
or command line can make it import an arbitrary module. To add a node kind, add one line:
``"master": "emulator.rig.nodes:make_master"``; the factory signature is
:data:`emulator.lockstep.node.NodeFactory` ``(config: bytes, peers: Mapping[str, Peer]) -> Node``.
"""

from __future__ import annotations

from collections.abc import Mapping
from importlib import import_module
from types import MappingProxyType
from typing import Final, cast

from emulator.errors import ConfigError
from emulator.lockstep.node import NodeFactory

NODE_KINDS: Final[Mapping[str, str]] = MappingProxyType(
    {
        "lockstep.counter": "emulator.lockstep.testnodes:make_counter",
        "lockstep.probe": "emulator.lockstep.testnodes:make_probe",
        "rig.master": "emulator.rig.master_node:make_master",
        "rig.slave": "emulator.rig.slave_node:make_slave",
        "rig.plant": "emulator.rig.plant_node:make_plant",
    }
)


def check_kind(kind: str) -> None:
    """Raise ConfigError, listing the known kinds, for an unregistered one."""
    if kind not in NODE_KINDS:
        known = ", ".join(sorted(NODE_KINDS))
        raise ConfigError(f"kind: {kind!r} is not a registered node kind (known: {known})")


def resolve(kind: str) -> NodeFactory:
    """The factory registered for ``kind`` (imports its module on first use)."""
    check_kind(kind)
    module, _, attr = NODE_KINDS[kind].partition(":")
    return cast(NodeFactory, getattr(import_module(module), attr))
