"""ROS 2 node wrappers: convert message -> call core -> publish."""
