"""Pure geometry of "Measure the twin" (issue 25): the printed targets as data, pose chaining
between camera, base sheet, arm and gripper cube, the measuring poses and the joint estimate
of the sheet's placement, the cube's mount and the joint offsets. No I/O, no OpenCV: the
image side is app/camera/."""
