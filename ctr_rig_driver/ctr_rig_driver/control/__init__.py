"""Control of the distal twist, ROS-free (``twist_loop``)."""
