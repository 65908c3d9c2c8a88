"""Control of the distal twist, ROS-free: the loop (``twist_loop``: feed-forward inverse and
feedback) and the settle rule it waits on after each command (``settle``).
"""
