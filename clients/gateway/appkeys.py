"""Typed keys of what the app and each request carry (aiohttp's AppKey / RequestKey)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from aiohttp import web

if TYPE_CHECKING:
    from .auth import TokenTable
    from .config import GatewayConfig
    from .hub import EventHub
    from .link import CellLink

CONFIG: web.AppKey[GatewayConfig] = web.AppKey("config")
TOKENS: web.AppKey[TokenTable] = web.AppKey("tokens")
HUB: web.AppKey[EventHub] = web.AppKey("hub")
LINK: web.AppKey[CellLink] = web.AppKey("link")
ROLE: web.RequestKey[str] = web.RequestKey("role")
