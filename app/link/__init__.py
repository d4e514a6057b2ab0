"""Serial link to the arm: protocol, CRC, driver (``ArmLink``) and the simulated arm."""

from app.link.driver import ArmLink, CommandRefused, LinkDown, LinkEvent, LinkStats
from app.link.faults import Faults
from app.link.protocol import ArmInfo, ArmStatus, ChannelInfo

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
]
