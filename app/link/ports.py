"""The serial ports an arm may be on: USB adapters (with vendor and product) and Bluetooth
``rfcomm`` devices (an HC-05 bound with ``rfcomm bind``)."""

from __future__ import annotations

import glob
from dataclasses import asdict, dataclass

from serial.tools import list_ports


@dataclass(frozen=True)
class PortInfo:
    device: str
    kind: str  # "usb", "bluetooth" or "serial"
    description: str = ""
    vid: int | None = None
    pid: int | None = None
    manufacturer: str = ""
    serial_number: str = ""

    def to_json(self) -> dict:
        return asdict(self)


# USB-serial chips found on UNOs and their clones, for a friendlier description.
KNOWN_USB = {
    (0x2341, 0x0043): "Arduino UNO",
    (0x2341, 0x0001): "Arduino UNO",
    (0x2A03, 0x0043): "Arduino UNO",
    (0x1A86, 0x7523): "CH340 USB-serial (UNO clone)",
    (0x0403, 0x6001): "FTDI USB-serial",
    (0x10C4, 0xEA60): "CP210x USB-serial",
}


def list_serial_ports() -> list[PortInfo]:
    """USB ports first (the likely arm), then Bluetooth, then the rest; sorted by device."""
    found: dict[str, PortInfo] = {}
    for p in list_ports.comports():
        if p.vid is not None:
            name = KNOWN_USB.get((p.vid, p.pid or 0), p.description or p.product or "")
            found[p.device] = PortInfo(
                p.device,
                "usb",
                name,
                p.vid,
                p.pid,
                p.manufacturer or "",
                p.serial_number or "",
            )
        elif "rfcomm" in p.device:
            found[p.device] = PortInfo(p.device, "bluetooth", "Bluetooth serial (rfcomm)")
    for dev in glob.glob("/dev/rfcomm*"):
        found.setdefault(dev, PortInfo(dev, "bluetooth", "Bluetooth serial (rfcomm)"))
    order = {"usb": 0, "bluetooth": 1, "serial": 2}
    return sorted(found.values(), key=lambda p: (order[p.kind], p.device))
