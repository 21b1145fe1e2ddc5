"""Incremental NeRF/SDF reconstruction trainer node.

Foundation stub: starts, declares the common parameters, publishes /diagnostics and exits cleanly
on SIGINT/SIGTERM. The algorithm is wired in by its own issue.
"""

from __future__ import annotations

import sys

from seafuse_bags.ros.node import SeaFuseNode, run_node


class ReconTrainerNode(SeaFuseNode):
    NODE_NAME = "recon_trainer"

    def __init__(self) -> None:
        super().__init__(self.NODE_NAME)


def main(args=None) -> int:
    return run_node(ReconTrainerNode, args)


if __name__ == "__main__":
    sys.exit(main())
