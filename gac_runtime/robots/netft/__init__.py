"""An ATI Net F/T box over RDT as the F/T source of any robot link (``link.ft.source: rdt``)."""

from gac_runtime.robots.netft.config import FtLinkConfig

__all__ = ["FtLinkConfig", "NetFtSensor"]


def __getattr__(name):
    if name == "NetFtSensor":
        from gac_runtime.robots.netft.sensor import NetFtSensor

        return NetFtSensor
    raise AttributeError(name)
