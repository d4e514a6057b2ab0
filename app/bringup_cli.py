"""``armpendant ports``, ``doctor`` and ``flash``: find the arm, say what is wrong with the link,
and put the firmware on the board."""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
from pathlib import Path

from app.link.ports import list_serial_ports
from app.link.probe import ProbeResult, open_error, probe

FIRMWARE_DIR = Path(__file__).resolve().parent.parent / "firmware"
MCU = "atmega328p"


def register(sub: argparse._SubParsersAction) -> None:
    ports = sub.add_parser("ports", help="list the serial ports an arm may be on")
    ports.add_argument("--json", action="store_true", help="one JSON list")
    ports.set_defaults(func=cmd_ports)

    doc = sub.add_parser(
        "doctor",
        help="check the link to the arm and say what to do about it",
        description="Probe --port (or every USB and Bluetooth port found) for the armpendant "
        "firmware and explain each problem: permission, busy, baud, firmware.",
    )
    doc.add_argument("--port", default=None, help="the port to check (default: all found)")
    doc.add_argument("--baud", type=int, default=115200, help="115200 (USB) or 9600 (HC-05)")
    doc.add_argument("--timeout", type=float, default=3.0, help="seconds to wait for the banner")
    doc.add_argument("--json", action="store_true", help="one JSON list of verdicts")
    doc.set_defaults(func=cmd_doctor)

    fl = sub.add_parser(
        "flash",
        help="build the firmware and upload it to the UNO with avrdude",
        description="Build firmware/ (make), upload it with avrdude over the UNO's Optiboot "
        "bootloader, then check that the new firmware answers.",
    )
    fl.add_argument("--port", required=True, help="the UNO's port, e.g. /dev/ttyACM0")
    fl.add_argument(
        "--baud",
        type=int,
        default=115200,
        help="the baud the firmware is built for and checked at (9600 for an HC-05 left at "
        "its factory rate)",
    )
    fl.add_argument(
        "--upload-baud",
        type=int,
        default=115200,
        help="the bootloader's baud (Optiboot on an UNO: 115200; old Nano bootloaders: 57600)",
    )
    fl.add_argument("--hex", default=None, help="upload this .hex instead of building one")
    fl.add_argument("--avrdude", default="avrdude", help="the avrdude program")
    fl.add_argument("--timeout", type=float, default=5.0, help="seconds to wait for the banner")
    fl.set_defaults(func=cmd_flash)


def cmd_ports(args: argparse.Namespace) -> int:
    found = list_serial_ports()
    if args.json:
        print(json.dumps([p.to_json() for p in found]))
        return 0
    if not found:
        print("no USB or Bluetooth serial ports found: plug the arm in, or bind the HC-05")
    for port in found:
        ids = f" [{port.vid:04x}:{port.pid:04x}]" if port.vid is not None else ""
        print(f"{port.device}\t{port.kind}\t{port.description}{ids}")
    return 0


def _say(v: ProbeResult) -> None:
    mark = "ok  " if v.ok else "FAIL"
    print(f"{mark} {v.port} @ {v.baud}: {v.message}")
    if v.advice:
        print(f"     -> {v.advice}")


def cmd_doctor(args: argparse.Namespace) -> int:
    targets = [args.port] if args.port else [p.device for p in list_serial_ports()]
    verdicts = [probe(t, args.baud, args.timeout) for t in targets]
    if args.json:
        print(json.dumps([v.to_json() for v in verdicts]))
    elif not targets:
        print("no USB or Bluetooth serial ports found: plug the arm in, or bind the HC-05")
    for v in verdicts if not args.json else []:
        _say(v)
    return 0 if verdicts and any(v.ok for v in verdicts) else 1


def _build(baud: int) -> Path:
    if not (FIRMWARE_DIR / "Makefile").exists():
        raise SystemExit(f"error: no firmware sources at {FIRMWARE_DIR}: use --hex FILE")
    if not shutil.which("avr-gcc"):
        raise SystemExit("error: avr-gcc is missing: sudo apt-get install gcc-avr avr-libc")
    run = subprocess.run(
        ["make", "-C", str(FIRMWARE_DIR), f"BAUD={baud}"], capture_output=True, text=True
    )
    if run.returncode:
        raise SystemExit(f"error: the firmware did not build:\n{run.stdout[-800:]}{run.stderr}")
    return FIRMWARE_DIR / "build" / "armpendant.hex"


def _port_free(port: str, baud: int) -> ProbeResult | None:
    """The verdict when the port cannot be opened (busy, permission, missing), else None."""
    import serial

    try:
        serial.Serial(port, baud, exclusive=True).close()
    except (OSError, serial.SerialException) as exc:
        return open_error(port, baud, exc)
    return None


def cmd_flash(args: argparse.Namespace) -> int:
    avrdude = shutil.which(args.avrdude)
    if not avrdude:
        print("error: avrdude is missing: sudo apt-get install avrdude")
        return 1
    problem = _port_free(args.port, args.upload_baud)
    if problem:
        _say(problem)
        return 1
    hexfile = Path(args.hex) if args.hex else _build(args.baud)
    if not hexfile.exists():
        print(f"error: no such firmware image: {hexfile}")
        return 1
    print(f"uploading {hexfile} to {args.port} at {args.upload_baud} baud ...")
    cmd = [avrdude, "-p", MCU, "-c", "arduino", "-P", args.port, "-b", str(args.upload_baud)]
    run = subprocess.run(
        [*cmd, "-D", "-U", f"flash:w:{hexfile}:i"], capture_output=True, text=True, timeout=120
    )
    if run.returncode:
        print(run.stderr[-1500:])
        print(
            "error: avrdude could not upload. Is it an UNO (Optiboot, 115200)? An old Nano "
            "bootloader talks 57600 (--upload-baud 57600); an HC-05 cannot reset the board "
            "for the bootloader: flash over USB."
        )
        return 1
    print("uploaded and verified; waiting for the new firmware's banner ...")
    verdict = probe(args.port, args.baud, args.timeout)
    _say(verdict)
    return 0 if verdict.ok else 1
