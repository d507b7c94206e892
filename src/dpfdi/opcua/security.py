"""Certificates, passwords and users of dpfdi's OPC UA links.

A password is read from a file (its first line) or an environment variable, never
from the configuration itself. A server's users are listed in a text file, one
``name:password`` per line (``#`` starts a comment); keep it readable by the
service account only. :func:`make_certificate` writes a self-signed application
instance certificate (DER) and its private key (PEM) for Basic256Sha256.
"""

from __future__ import annotations

import os
import socket
from pathlib import Path
from typing import Any

from dpfdi.errors import ConfigError

__all__ = [
    "CLIENT_URI",
    "PUBLISHER_URI",
    "SIMULATOR_URI",
    "PasswordUsers",
    "make_certificate",
    "read_password",
    "read_users",
]

#: Application URIs: a certificate names the application it belongs to; dpfdi's
#: client and its publishing server are one application with one certificate.
CLIENT_URI = "urn:dpfdi:supervisor"
PUBLISHER_URI = CLIENT_URI
SIMULATOR_URI = "urn:dpfdi:simulated-vessel"


def read_password(password_file: str | None, password_env: str | None, where: str) -> str:
    """The password from its file or environment variable.

    >>> import os; os.environ["DPFDI_TEST_SECRET"] = "s3cret"
    >>> read_password(None, "DPFDI_TEST_SECRET", "vessel.toml")
    's3cret'
    """
    if password_env is not None:
        value = os.environ.get(password_env)
        if value is None:
            raise ConfigError(f"{where}: opcua.password_env: the environment variable "
                              f"{password_env} is not set")
        return value
    if password_file is None:
        raise ConfigError(f"{where}: opcua: no password_file or password_env for the user")
    try:
        lines = Path(password_file).read_text(encoding="utf-8").splitlines()
    except OSError as error:
        raise ConfigError(f"{where}: opcua.password_file: {password_file}: cannot read: "
                          f"{error.strerror or error}") from None
    if not lines or not lines[0]:
        raise ConfigError(f"{where}: opcua.password_file: {password_file} is empty")
    return lines[0]


def read_users(path: str | Path) -> dict[str, str]:
    """Users of a server from a file of ``name:password`` lines.

    >>> import tempfile
    >>> with tempfile.NamedTemporaryFile("w", suffix=".txt", delete=False) as f:
    ...     _ = f.write("# operators\\ndpo:bridge\\n")
    >>> read_users(f.name)
    {'dpo': 'bridge'}
    """
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as error:
        raise ConfigError(f"{path}: cannot read the users file: "
                          f"{error.strerror or error}") from None
    users: dict[str, str] = {}
    for number, line in enumerate(text.splitlines(), start=1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        name, colon, password = line.partition(":")
        if not colon or not name.strip() or not password:
            raise ConfigError(f"{path}: line {number}: expected name:password")
        users[name.strip()] = password
    if not users:
        raise ConfigError(f"{path}: no user (expected lines name:password)")
    return users


class PasswordUsers:
    """asyncua user manager of the users of :func:`read_users`.

    A session with an unknown user or a wrong password is refused; anonymous sessions
    are refused too (the server does not offer the anonymous token).
    """

    def __init__(self, users: dict[str, str]) -> None:
        self.users = dict(users)

    def get_user(
        self, iserver: Any, username: str | None = None, password: str | None = None,
        certificate: Any = None,
    ) -> Any:
        """The session's user, or ``None`` to refuse it."""
        from asyncua.crypto.permission_rules import User, UserRole

        if username is None or self.users.get(username) != password:
            return None
        return User(role=UserRole.User, name=username)


def make_certificate(certificate: Path, private_key: Path, uri: str) -> None:
    """Write a self-signed certificate (DER) and key (PEM).

    Files that exist and match are kept.
    """
    import asyncio

    from asyncua.crypto.cert_gen import setup_self_signed_certificate
    from cryptography.x509.oid import ExtendedKeyUsageOID

    asyncio.run(setup_self_signed_certificate(
        private_key, certificate, uri, socket.gethostname(),
        [ExtendedKeyUsageOID.CLIENT_AUTH, ExtendedKeyUsageOID.SERVER_AUTH],
        {"commonName": uri.rsplit(":", 1)[-1], "organizationName": "dpfdi"},
    ))


async def secure_server(
    server: Any, *, certificate: str | Path | None, private_key: str | Path | None,
    unencrypted: bool, users: dict[str, str] | None,
) -> None:
    """Set a server's security policies and identity tokens.

    Basic256Sha256 (Sign, Sign & Encrypt) when a certificate is given, no security
    only if ``unencrypted``; user names from ``users``, else anonymous.
    """
    from asyncua import ua

    policies = []
    if (certificate is None) != (private_key is None):
        raise ConfigError("a server's certificate and private key go together; give both")
    if certificate is not None and private_key is not None:
        for path in (certificate, private_key):
            if not Path(path).is_file():
                raise ConfigError(f"{path}: no such certificate or key file")
        await server.load_certificate(str(certificate))
        await server.load_private_key(str(private_key))
        policies += [ua.SecurityPolicyType.Basic256Sha256_SignAndEncrypt,
                     ua.SecurityPolicyType.Basic256Sha256_Sign]
    if unencrypted or not policies:
        if not unencrypted:
            raise ConfigError("no certificate given: pass one (and its private key), or allow "
                              "unencrypted connections explicitly")
        policies.append(ua.SecurityPolicyType.NoSecurity)
    server.set_security_policy(policies)
    if users is not None:
        server.iserver.user_manager = PasswordUsers(users)
        server.set_identity_tokens([ua.UserNameIdentityToken])
    else:
        server.set_identity_tokens([ua.AnonymousIdentityToken, ua.UserNameIdentityToken])
