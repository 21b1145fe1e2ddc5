"""ICP aligner node (LiDAR odometry, cloud-to-map registration).

Foundation stub: starts, declares the common parameters, publishes /diagnostics and exits cleanly
on SIGINT/SIGTERM. The algorithm is wired in by its own issue.
"""

from __future__ import annotations

import sys

from seafuse_bags.ros.node import SeaFuseNode, run_node


class IcpNode(SeaFuseNode):
    NODE_NAME = "icp_aligner"

    def __init__(self) -> None:
        super().__init__(self.NODE_NAME)


def main(args=None) -> int:
    return run_node(IcpNode, args)


if __name__ == "__main__":
    sys.exit(main())
