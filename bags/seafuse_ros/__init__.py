"""SeaFuse ROS 2 plumbing: the node base (QoS, diagnostics, parameters, shutdown), the message
converters, the suite launcher and the `seafuse` command line.

It imports `seafuse_common` only; the packages with nodes or subcommands register them through
entry points (`seafuse.cli`, `seafuse.nodes`), as ros2cli finds its verbs.
"""

__version__ = "0.1.0"
