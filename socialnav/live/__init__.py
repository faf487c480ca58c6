"""The live node: its core (``node``), the middleware protocol and vocabulary the adapters share
(``protocol``), the rospy and rclpy adapters (``ros1``, ``ros2``), which import only ``protocol``.
The contracts: docs/architecture.md, "The live node"."""
