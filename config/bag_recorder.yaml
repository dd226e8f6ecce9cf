# bag_recorder parameters (ros2 run dpm_ros bag_recorder --ros-args --params-file <this> -p output:=bags/run1).
# Writes a rosbag2 bag directory: metadata.yaml (version 9) + <dir>_0.mcap, <dir>_1.mcap ... (see msg_docs/bags.md).
bag_recorder:
  ros__parameters:
    output: ""                # bag directory; "" -> rosbag2_<date>-<time> in the working directory; must not exist or be empty
    topics: []                # topics to record; [] -> every topic of the graph (topics that appear later too)
    exclude: []               # exact names or glob patterns, e.g. ["/rosout", "/parameter_events", "/ground_truth/*"]
    include_hidden: false     # with topics: [], also record hidden topics (a name part starting with _)
    compression: none         # MCAP chunk compression: none | zstd | lz4
    chunk_size: 1048576       # [bytes] uncompressed size of an MCAP chunk
    max_bag_size: 0           # [bytes] start the next file after this much data (0: never split by size)
    max_bag_duration: 0.0     # [s] start the next file after this much log time (0: never split by time)
    discovery_period: 0.5     # [s] graph scan for new topics
    flush_period: 1.0         # [s] write the chunk in progress at least this often: what a SIGKILL can lose (0: off)
    queue_depth: 1000         # history depth of every subscription (reliable where all publishers are)
    use_sim_time: false       # true: log_time from /clock (sim time); false: the DDS reception time
