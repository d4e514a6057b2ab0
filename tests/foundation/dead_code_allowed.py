"""Names vulture cannot see used (test_dead_code.py): each one says who uses it.

Not imported by anything: vulture reads it as source, and every name here counts as used.
"""
# ruff: noqa: B018, F821

# the scripting client's public API (app/client.py docstring, docs/api.md)
_.in_control
# an error code of the serial protocol, sent by the firmware (docs/protocol.md)
_.EEPROM
# ProgramRunner's commands, called by name: api_teach's /program/{action} routes
_.resume
# viser handle attributes: set here, read by viser
_.up_direction
_.disabled
# OpenCV ArUco detector parameters: set here, read by cv2 (app/camera/markers.py)
_.cornerRefinementMethod
_.cornerRefinementWinSize
_.cornerRefinementMaxIterations
_.cornerRefinementMinAccuracy
# paho-mqtt client setting: set here, read by paho (app/lab/link.py)
_.pending_calls_threshold
