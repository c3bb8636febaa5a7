"""rosbag2 analysis without ROS: a recording read, replayed through the pipeline, written as tables, a figure, a bag."""
