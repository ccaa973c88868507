"""ROS 2 adapter: node logic without transport (``node``, ``pose``, ``tf``, ``params``), the
DDS transport (``dds``, ``messages``; needs ``cyclonedds``) and a thin ``rclpy`` layer.

Importing this package imports no middleware; ``dds`` and ``rclpy_node`` do.
"""
