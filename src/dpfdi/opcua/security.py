"""Certificates, passwords and users of dpfdi's OPC UA links.

A password is read from a file (its first line) or an environment variable, never
from the configuration itself. A server's users are those of an operator station's
users file (names, roles and argon2 hashes only, written by ``dpfdi hmi-user``): one
list of people for the station and for OPC UA, no password stored in clear.
:func:`make_certificate` writes a self-signed application instance certificate (DER)
and its private key (PEM) for Basic256Sha256.

Trust, both ways. A server given a trust list (a folder of certificates, DER or
PEM) accepts a secure session only from a client whose certificate is in it, or
is signed by a CA certificate in it, and is valid now, for the client's
application URI and for a client's use (:class:`TrustList`); any other is refused
with BadCertificateUntrusted (or the check that failed) and a warning in the log.
A client given the server's certificate (``server_certificate``) connects only to
the server that presents exactly that certificate (:func:`check_pinned`), instead
of trusting the certificate the server offers.
"""

from __future__ import annotations

import hashlib
import logging
import os
import socket
from pathlib import Path
from typing import TYPE_CHECKING, Any

from dpfdi.errors import ConfigError, SessionRefused

if TYPE_CHECKING:
    from dpfdi.hmi.users import Users

__all__ = [
    "CLIENT_URI",
    "PUBLISHER_URI",
    "SIMULATOR_URI",
    "PasswordUsers",
    "TrustList",
    "check_pinned",
    "trust_list",
    "make_certificate",
    "read_password",
]

_log = logging.getLogger(__name__)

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


class PasswordUsers:
    """asyncua user manager of the users of an operator station's users file.

    A session with an unknown user or a wrong password is refused; anonymous sessions
    are refused too (the server does not offer the anonymous token).
    """

    def __init__(self, users: Users) -> None:
        self.users = users

    def get_user(
        self, iserver: Any, username: str | None = None, password: str | None = None,
        certificate: Any = None,
    ) -> Any:
        """The session's user, or ``None`` to refuse it."""
        from asyncua.crypto.permission_rules import User, UserRole

        if username is None or password is None:
            return None
        user = self.users.verify(username, password)
        return None if user is None else User(role=UserRole.User, name=user.name)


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


class TrustList:
    """asyncua certificate validator of a folder of trusted certificates.

    A client's certificate must be in ``folder`` or signed by a CA there, not
    revoked, valid now, name the client's application URI and allow a client's
    use (asyncua's ``TRUSTED_VALIDATION``).
    """

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)
        if not self.folder.is_dir():
            raise ConfigError(f"{folder}: no such folder of trusted client certificates")
        if not [p for p in self.folder.iterdir() if p.suffix.lower() in (".der", ".pem")]:
            raise ConfigError(f"{folder}: no certificate (.der or .pem) in the folder of "
                              "trusted client certificates")
        self._validator: Any = None

    async def load(self) -> None:
        """Read the folder's certificates."""
        from asyncua.crypto.truststore import TrustStore
        from asyncua.crypto.validator import CertificateValidator, CertificateValidatorOptions

        store = TrustStore([self.folder], [])
        await store.load()
        options = (CertificateValidatorOptions.TRUSTED_VALIDATION
                   | CertificateValidatorOptions.PEER_CLIENT)
        self._validator = CertificateValidator(options, store)
        # The store logs every untrusted certificate with a traceback; one warning says it.
        logging.getLogger("asyncua.crypto.truststore").setLevel(logging.CRITICAL)

    async def __call__(self, certificate: Any, application: Any) -> None:
        """Raise asyncua's ServiceError unless the client is trusted."""
        from asyncua import ua
        from asyncua.common.utils import ServiceError

        if self._validator is None:
            await self.load()
        try:
            await self._validator(certificate, application)
        except ServiceError as error:
            _log.warning("refused the OPC UA client %s (certificate %s, SHA-256 %s): %s",
                         application.ApplicationUri, certificate.subject.rfc4514_string(),
                         _fingerprint(_der(certificate)), ua.StatusCode(error.code).name)
            raise


def trust_list(folder: str | Path | None, certificate: str | Path | None) -> TrustList | None:
    """The trust list of ``folder`` for a server with ``certificate`` (checked now)."""
    if folder is None:
        return None
    if certificate is None:
        raise ConfigError("a trust list of client certificates needs the server's own "
                          "certificate and key (Sign or Sign & Encrypt)")
    return TrustList(folder)


def check_pinned(pinned: str | Path, offered: bytes, url: str, where: str) -> None:
    """Refuse a server whose certificate (DER) is not the pinned one."""
    expected = _der(_load(pinned, where))
    if offered != expected:
        raise SessionRefused(
            f"{where}: opcua.server_certificate: {pinned}: the server at {url} presents "
            f"another certificate (SHA-256 {_fingerprint(offered)}, pinned "
            f"{_fingerprint(expected)}); if its certificate was renewed, pin the new one")


def _load(path: str | Path, where: str) -> Any:
    from cryptography import x509

    try:
        data = Path(path).read_bytes()
    except OSError as error:
        raise ConfigError(f"{where}: {path}: cannot read the certificate: "
                          f"{error.strerror or error}") from None
    try:
        if data.lstrip().startswith(b"-----BEGIN"):
            return x509.load_pem_x509_certificate(data)
        return x509.load_der_x509_certificate(data)
    except ValueError:
        raise ConfigError(f"{where}: {path}: not a certificate (DER or PEM)") from None


def _der(certificate: Any) -> bytes:
    from cryptography.hazmat.primitives.serialization import Encoding

    return bytes(certificate.public_bytes(Encoding.DER))


def _fingerprint(der: bytes) -> str:
    """The first 16 hex digits of a certificate's SHA-256.

    >>> _fingerprint(b"certificate")
    '03d66dd08835c1ca'
    """
    return hashlib.sha256(der).hexdigest()[:16]


async def secure_server(
    server: Any, *, certificate: str | Path | None, private_key: str | Path | None,
    unencrypted: bool, users: Users | None, trusted_clients: TrustList | None = None,
) -> None:
    """Set a server's security policies and identity tokens.

    Basic256Sha256 (Sign, Sign & Encrypt) when a certificate is given, no security
    only if ``unencrypted``; user names from ``users``, else anonymous; a secure
    session only from a client that ``trusted_clients`` trusts, if given.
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
    if trusted_clients is not None:
        trust_list(trusted_clients.folder, certificate)
        await trusted_clients.load()
        server.set_certificate_validator(trusted_clients)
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
