# bag_player parameters (ros2 run dpm_ros bag_player --ros-args --params-file <this> -p bag:=bags/run1).
# Publishes the raw CDR of a bag with its original timing; QoS as the original publishers offered it.
bag_player:
  ros__parameters:
    bag: ""                   # bag directory or .mcap file (required)
    rate: 1.0                 # playback speed factor (2.0: twice as fast)
    start_offset: 0.0         # [s] skip this much of the bag's start
    loop: false               # start over at the end (then the player runs until stopped)
    topics: []                # topics to play; [] -> all
    exclude: []               # exact names or glob patterns not to play
    remap: []                 # renames, each "from:=to" (absolute names), e.g. ["/vehicle/odom:=/replay/odom"]
    publish_clock: false      # publish /clock from the bag's time (its own /clock topic is then not played)
    clock_rate: 40.0          # [Hz] /clock messages per wall second (plus one before each message)
    wait_for_subscribers: 0   # start once every played topic has this many subscribers (0: at once)
    wait_timeout: 0.0         # [s] play anyway after waiting this long (0: wait forever)
    qos_depth: 100            # history depth of the publishers
    ack_timeout: 5.0          # [s] at the end, wait for reliable subscribers to acknowledge (0: exit at once)
