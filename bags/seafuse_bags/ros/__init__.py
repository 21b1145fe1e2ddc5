"""ROS 2 side of the bag tooling: player, recorder, importers, replay and the suite benchmarks."""
