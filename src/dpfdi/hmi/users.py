"""The operator station's users file: names, roles and argon2 password hashes.

A TOML file with one table per user::

    [users.jsmith]
    role = "operator"          # may acknowledge
    password = "$argon2id$v=19$m=65536,t=3,p=4$..."

    [users.chief]
    role = "engineer"          # may also shelve and take alarms out of service

Passwords are never stored: only their argon2id hash (argon2-cffi's defaults), written by
``dpfdi hmi-user``. A malformed file is refused naming the file and the user.
"""

from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path

from argon2 import PasswordHasher
from argon2.exceptions import InvalidHashError, VerificationError, VerifyMismatchError

from dpfdi.errors import ConfigError

__all__ = ["Role", "User", "Users", "add_user"]

#: A user name: letters, digits and ``._-``, as it appears in the alarm record.
NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,63}$")

_HASHER = PasswordHasher()


class Role(StrEnum):
    """What a user may do: an operator acknowledges; an engineer also shelves."""

    OPERATOR = "operator"
    ENGINEER = "engineer"


@dataclass(frozen=True)
class User:
    """A user of the operator station."""

    name: str
    role: Role
    password_hash: str

    def may(self, engineer_only: bool) -> bool:
        """Whether the role allows an action (``engineer_only``: shelving and the like)."""
        return self.role is Role.ENGINEER or not engineer_only


class Users:
    """The users of a users file (none: the station is read-only)."""

    def __init__(self, users: dict[str, User] | None = None) -> None:
        self._users = dict(users or {})

    @classmethod
    def load(cls, path: str | Path) -> Users:
        """Read a users file; :class:`ConfigError` naming the file and user if malformed."""
        try:
            data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
        except OSError as error:
            raise ConfigError(f"{path}: cannot read the users file: {error.strerror}") from None
        except UnicodeDecodeError:
            raise ConfigError(f"{path}: not a users file (expected UTF-8 TOML text)") from None
        except tomllib.TOMLDecodeError as error:
            raise ConfigError(f"{path}: not valid TOML: {error}") from None
        table = data.get("users", {})
        if not isinstance(table, dict):
            raise ConfigError(f"{path}: [users] must be a table of users")
        users = {}
        for name, entry in table.items():
            where = f"{path}: users.{name}"
            if not NAME.match(name):
                raise ConfigError(f"{where}: a name is letters, digits and ._- (up to 64)")
            if not isinstance(entry, dict):
                raise ConfigError(f"{where}: expected a table with role and password")
            try:
                role = Role(str(entry.get("role")))
            except ValueError:
                raise ConfigError(f"{where}.role: expected operator or engineer, "
                                  f"got {entry.get('role')!r}") from None
            password = entry.get("password")
            if not isinstance(password, str) or not password.startswith("$argon2"):
                raise ConfigError(f"{where}.password: expected an argon2 hash "
                                  "(write it with dpfdi hmi-user)")
            users[name] = User(name, role, password)
        return cls(users)

    def __len__(self) -> int:
        return len(self._users)

    def verify(self, name: str, password: str) -> User | None:
        """The user if the password is theirs, else ``None`` (same cost for an unknown name)."""
        user = self._users.get(name)
        try:
            if user is None:
                _HASHER.verify(_DUMMY, password)
                return None
            _HASHER.verify(user.password_hash, password)
        except (VerifyMismatchError, VerificationError, InvalidHashError):
            return None
        return user

    def get(self, name: str) -> User | None:
        """The user with this name, or ``None``."""
        return self._users.get(name)


_DUMMY = _HASHER.hash("not a password of anyone")


def add_user(path: str | Path, name: str, role: str, password: str) -> User:
    """Add or replace a user in the users file (created if missing)."""
    if not NAME.match(name):
        raise ConfigError(f"user name {name!r}: letters, digits and ._- (up to 64)")
    try:
        chosen = Role(role)
    except ValueError:
        raise ConfigError(f"--role {role!r}: expected operator or engineer") from None
    if len(password) < 8:
        raise ConfigError("the password must have at least 8 characters")
    file = Path(path)
    users = Users.load(file) if file.exists() else Users()
    user = User(name, chosen, _HASHER.hash(password))
    entries = {**users._users, name: user}
    lines = ["# dpfdi operator station users: role operator or engineer, argon2 hashes only", ""]
    for entry in entries.values():
        lines += [f"[users.{entry.name}]", f'role = "{entry.role.value}"',
                  f'password = "{entry.password_hash}"', ""]
    try:
        file.write_text("\n".join(lines), encoding="utf-8")
    except OSError as error:
        raise ConfigError(f"{file}: cannot write: {error.strerror}") from None
    return user
