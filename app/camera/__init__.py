"""The image side of "Measure the twin" (issue 25): printable targets, photo decoding, ArUco
and ChArUco detection, camera calibration, photo -> TCP, the server's measure flow and the
``armpendant camera`` commands. The geometry it feeds is kinematics/camera/."""

import os

# a decompression bomb is refused by the decoder itself (read before OpenCV loads)
os.environ.setdefault("OPENCV_IO_MAX_IMAGE_PIXELS", str(60_000_000))
