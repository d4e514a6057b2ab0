"""Serial link to the arm: protocol, CRC, driver (``ArmLink``) and the simulated arm."""

from app.link.driver import ArmLink, CommandRefused, LinkDown, LinkEvent, LinkStats
from app.link.faults import Faults
from app.link.protocol import ArmInfo, ArmStatus, ChannelInfo
from app.link.pty_sim import PtySim, start_pty_sim
from app.link.sim import SimArm

__all__ = [
    "ArmInfo",
    "ArmLink",
    "ArmStatus",
    "ChannelInfo",
    "CommandRefused",
    "Faults",
    "LinkDown",
    "LinkEvent",
    "LinkStats",
    "PtySim",
    "SimArm",
    "start_pty_sim",
]
