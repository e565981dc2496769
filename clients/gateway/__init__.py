"""The HTTP gateway: JSON over HTTP and Server-Sent Events for clients without Zenoh, and the
live web viewer (``static/``) — one Zenoh connection to the cell, any number of browsers.

Run it with ``axiscal gateway``; embed it with :func:`create_app`. The API is documented
at ``/api/openapi.json``; roles and token placement in :mod:`.auth` and :mod:`.config`.
"""

from .app import create_app, serve
from .config import PERMISSIONS, ConfigError, GatewayConfig, check_listen, load_config, parse_config
from .openapi import openapi

__all__ = ["ConfigError", "GatewayConfig", "PERMISSIONS", "check_listen", "create_app", "load_config", "openapi", "parse_config", "serve"]
