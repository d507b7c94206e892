"""``[opcua]``: each instrument's node, and how to connect.

Each instrument (of each thruster, for a vessel) is mapped to a NodeId
(``ns=2;s=T1.ia``, ``i=1234``) or to a browse path from the Objects folder
(``/2:Vessel/2:T1/2:ia``): by ``node_template`` with the placeholders
``{thruster}``, ``{instrument}`` and ``{column}``, and by ``nodes`` entries that
override it (``"T2.n" = "ns=3;i=1017"``). The connection is secure unless the file
says otherwise: the default is Basic256Sha256 Sign & Encrypt with the client's
certificate and a user name whose password comes from a file or an environment
variable; ``security_policy = "None"`` and ``anonymous = true`` must be written out.
``server_certificate`` pins the source server's certificate (DER or PEM): the
client connects only to a server that presents exactly it; without it the
client trusts the certificate the server offers. dpfdi's own server
(``--publish``) takes its users from ``publish_users`` (an operator station's users
file: argon2 hashes, written by ``dpfdi hmi-user``) and, with
``publish_trusted_clients`` (a folder of client certificates, or of the CA
certificates that signed them), accepts only the clients it trusts.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from dpfdi.configuration.sections import Problems, Section

__all__ = ["OpcUaSection"]


class OpcUaSection(Section):
    """``[opcua]``: NodeIds, security, credentials, timing.

    Times in seconds. ``staleness`` is how long a reading is held for the model's
    sample times after it was taken; ``reconnect_initial`` and ``reconnect_max``
    bound the exponential backoff between connection attempts.
    """

    node_template: str | None = None
    nodes: dict[str, str] = Field(default_factory=dict)
    security_policy: Literal["Basic256Sha256", "None"] = "Basic256Sha256"
    security_mode: Literal["SignAndEncrypt", "Sign", "None"] = "SignAndEncrypt"
    certificate: str | None = None
    private_key: str | None = None
    server_certificate: str | None = None
    user: str | None = None
    password_file: str | None = None
    password_env: str | None = None
    anonymous: bool = False
    publish_users: str | None = None
    publish_trusted_clients: str | None = None
    staleness: float = Field(default=0.5, gt=0)
    reconnect_initial: float = Field(default=0.5, gt=0)
    reconnect_max: float = Field(default=30.0, gt=0)

    @model_validator(mode="after")
    def _consistent(self) -> OpcUaSection:
        unsecured = self.security_policy == "None"
        if unsecured != (self.security_mode == "None"):
            raise Problems((("security_mode",), "security_policy 'None' goes with "
                            "security_mode 'None', and Basic256Sha256 with Sign or "
                            f"SignAndEncrypt; got {self.security_policy!r} with "
                            f"{self.security_mode!r}"))
        if not unsecured:
            for key in ("certificate", "private_key"):
                if getattr(self, key) is None:
                    raise Problems(((key,), f"required by security_policy "
                                    f"{self.security_policy!r}: the client's "
                                    f"{key.replace('_', ' ')} "
                                    "file (PEM or DER)"))
        if self.anonymous and self.user is not None:
            raise Problems((("user",), "anonymous = true and a user exclude each other"))
        if not self.anonymous:
            if self.user is None:
                raise Problems((("user",), "required unless anonymous = true: the OPC UA user "
                                "name (its password from password_file or password_env)"))
            if (self.password_file is None) == (self.password_env is None):
                raise Problems((("password_file",), "give either password_file or "
                                "password_env for the user's password, "
                                + ("not both" if self.password_file else "one is required")))
        if unsecured and self.publish_trusted_clients is not None:
            raise Problems((("publish_trusted_clients",), "a trust list of client "
                            "certificates needs security_policy 'Basic256Sha256'"))
        if self.reconnect_max < self.reconnect_initial:
            raise Problems((("reconnect_max",), f"{self.reconnect_max:g} s is below "
                            f"reconnect_initial {self.reconnect_initial:g} s"))
        return self

    def node(self, thruster: str | None, instrument: str, column: str) -> str | None:
        """One instrument's NodeId or browse path (``None``: none).

        >>> section = OpcUaSection(node_template="ns=2;s={thruster}.{instrument}",
        ...                        nodes={"T2.n": "ns=2;i=7"}, security_policy="None",
        ...                        security_mode="None", anonymous=True)
        >>> section.node("T1", "n", "n"), section.node("T2", "n", "n")
        ('ns=2;s=T1.n', 'ns=2;i=7')
        """
        key = f"{thruster}.{instrument}" if thruster else instrument
        if key in self.nodes:
            return self.nodes[key]
        if self.node_template is None:
            return None
        return self.node_template.format(thruster=thruster or "", instrument=instrument,
                                         column=column)
