"""The vehicle CAN bus: protocol (``auv.dbc`` + cantools), link, validation, hub, logging.

Public API (details in each module's docstring):

* autopilot side: :class:`VehicleLink` (abstract), :class:`CanVehicleLink` (python-can),
  :class:`NavSample`  -- :mod:`.link`
* vehicle / SIL side: :class:`CanNavPublisher`, :class:`CommandSample`, :class:`StatusSample`
  -- :mod:`.vehicle`
* bus configuration: :func:`open_bus`, :func:`validate_bus_config` -- :mod:`.bus`
* socketcand client: :class:`SocketcandBus` (a python-can bus with a batch path for frame
  groups) -- :mod:`.socketcand`
* loopback socketcand hub: :class:`CanHub`, :class:`HubLocalBus`, :func:`start_hub_thread`,
  :func:`start_hub_process`, :func:`hub_bus_config` -- :mod:`.hub`
* bus logging: :class:`BusLogger`, :func:`run_log_path` -- :mod:`.buslog`
* wire format: :mod:`.protocol` (frame groups, CRC, constants); validation rules and
  :class:`RxStats`: :mod:`.validation`; fault injection: :mod:`.faults`
* DroneCAN actuators (``can.actuator_protocol: dronecan``): :mod:`.dronecan` -- the codec
  (:mod:`.dronecan.codec`, :mod:`.dronecan.messages`), the autopilot's node (:mod:`.dronecan.node`),
  :class:`~.dronecan.link.DroneCanVehicleLink`, the profile config (:mod:`.dronecan.profile`), the
  ``dronecan``-package peer nodes (:mod:`.dronecan.peer`) and the ``auv-can`` tools (:mod:`.dronecan.tools`)
"""

from .bus import open_bus, validate_bus_config
from .buslog import BusLogger, run_log_path
from .hub import CanHub, HubLocalBus, HubProcess, hub_bus_config, start_hub_process, start_hub_thread
from .link import CanVehicleLink, NavSample, VehicleLink
from .protocol import DBC_PATH
from .socketcand import SocketcandBus
from .validation import REJECT_REASONS, RxStats
from .vehicle import CanNavPublisher, CommandSample, StatusSample

__all__ = [
    "BusLogger", "CanHub", "CanNavPublisher", "CanVehicleLink", "CommandSample", "DBC_PATH", "HubLocalBus",
    "HubProcess", "NavSample", "REJECT_REASONS", "RxStats", "SocketcandBus", "StatusSample", "VehicleLink",
    "hub_bus_config", "open_bus",
    "run_log_path", "start_hub_process", "start_hub_thread", "validate_bus_config",
]
