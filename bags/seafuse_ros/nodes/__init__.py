"""ROS 2 node executables of seafuse_ros: convert message -> call core -> publish."""
