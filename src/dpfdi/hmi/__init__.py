"""The operator station: the supervisor's store in a browser (FastAPI, server-rendered)."""

from __future__ import annotations

from dpfdi.hmi.context import Station
from dpfdi.hmi.main import create_app
from dpfdi.hmi.server import BackgroundServer, parse_bind, serve
from dpfdi.hmi.users import Role, User, Users, add_user

__all__ = ["BackgroundServer", "Role", "Station", "User", "Users", "add_user", "create_app",
           "parse_bind", "serve"]
