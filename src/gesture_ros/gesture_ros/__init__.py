"""What every node of the pipeline shares: parameters from one typed table, the node main, ROS time
conversions and throttled warnings (:mod:`gesture_ros.parameters`, :mod:`gesture_ros.main`,
:mod:`gesture_ros.stamps`, :mod:`gesture_ros.throttle`)."""
