"""rosbag2 analysis without ROS: a recording read, replayed through the pipeline, and written as tables, a figure and a bag."""
