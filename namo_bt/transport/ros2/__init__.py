"""ROS 2 link: the backend interface of the skills mapped onto ROS 2 topics over rmw_zenoh's conventions.

No ROS installation is needed: key expressions, liveliness tokens and sample attachments follow the
rmw_zenoh design document, CDR payloads and RIHS01 type hashes come from ``rosbags``. See README.md here.
"""
