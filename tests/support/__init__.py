"""Helpers shared by the test areas: a real server and its clients (``server``), the wire
protocol over a real port (``wire``), the firmware in simavr (``emulator``), the bootloader
fake avrdude talks to (``optiboot_fake``), a viser client (``viser_client``), the browser
pendant (``browser``), the robot data several areas read (``robots``). No test module imports
another area's tests; they import from here."""
