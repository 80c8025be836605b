# Parameters of the bag_player node (src/gesture_bag/gesture_bag/player_node.py).
# Start: bag_player --ros-args --params-file config/bag_player.yaml -p bag:=output/run1
# A missing or corrupt bag, or a bad value, stops the node with a message naming it (exit 2).
bag_player:
  ros__parameters:
    bag: ""                    # required: bag directory (or a bare .mcap / .db3 file)
    rate: 1.0                  # 1 = recorded timing, >1 faster, 0 = as fast as possible
    publish_clock: false       # publish /clock with the bag's time; needed when rate != 1 (use_sim_time downstream)
    clock_rate_hz: 100.0       # /clock rate between messages
    topics: [""]               # replay only these topics ("" entries ignored; none = every topic)
    remap: [""]                # "from:=to" entries: publish recorded topic 'from' on 'to'
    loop: false                # start again after the last message (replayed time keeps increasing)
    start_paused: false        # wait for the ~/resume service (std_srvs/Trigger); ~/pause pauses
    start_delay_s: 0.5         # let DDS discovery match subscribers before the first message
    wait_for_subscribers: 0    # and wait until every replayed topic has this many subscribers...
    wait_timeout_s: 60.0       # ...for at most this long (the model loads in 20-30 s on a loaded 2-core machine)
    exit_when_done: true       # exit after the last message
