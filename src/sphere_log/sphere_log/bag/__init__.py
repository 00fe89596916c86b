"""rosbag2-compatible MCAP bags without ROS: write, split, recover, read, describe.

- :mod:`.qos`: QoS profiles as rosbag2 stores them (``offered_qos_profiles`` YAML).
- :mod:`.metadata`: ``metadata.yaml`` version 9, built from the bag's files.
- :mod:`.writer`: the writer with periodic chunk flushes and file splitting.
- :mod:`.recover`: turns the files of a killed recording into a complete bag in place.
- :mod:`.reader`: bag directory or single ``.mcap`` -> topics, counts, messages in time order.
"""
