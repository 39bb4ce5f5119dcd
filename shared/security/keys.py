"""Make a vehicle's credentials and TLS certificates (``seapick keys init``).

Layout of the key directory (mode 0700; secrets 0600):

    passwords.txt          the router's user:password dictionary (vehicle side only)
    <identity>.secret      one identity's password, for its client config
    ca.pem / ca.key        the vehicle's own certificate authority
    router.pem / router.key  the vehicle router's TLS certificate (names: the given hosts)
"""

from __future__ import annotations

import datetime as dt
import ipaddress
import os
import secrets
import stat
from dataclasses import dataclass
from pathlib import Path

# Who may join. surface: the boat's station (drives, commands); vehicle: the services on the
# companion computer (they command each other, e.g. sequencer -> vehicle); logger: a recorder
# that reads everything and commands nothing.
IDENTITIES = ("surface", "vehicle", "logger")
SECRET_MODE = 0o600


class KeyError_(ValueError):
    """A key directory that is missing, incomplete or readable by others."""


@dataclass(frozen=True)
class KeySet:
    directory: Path

    @property
    def passwords(self) -> Path:
        return self.directory / "passwords.txt"

    @property
    def ca_cert(self) -> Path:
        return self.directory / "ca.pem"

    @property
    def router_cert(self) -> Path:
        return self.directory / "router.pem"

    @property
    def router_key(self) -> Path:
        return self.directory / "router.key"

    def secret(self, identity: str) -> Path:
        return self.directory / f"{identity}.secret"

    def password(self, identity: str) -> str:
        path = self.secret(identity)
        check_private(path)
        return path.read_text().strip()


def check_private(path: Path) -> None:
    """Refuse a secret file that is missing or readable by group/others."""
    try:
        mode = path.stat().st_mode
    except FileNotFoundError:
        raise KeyError_(f"{path}: missing (make keys with `seapick keys init`)") from None
    if mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise KeyError_(
            f"{path}: mode {stat.S_IMODE(mode):o} lets others read it; chmod 600 {path}"
        )


def _write_secret(path: Path, data: bytes) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, SECRET_MODE)
    with os.fdopen(fd, "wb") as f:
        f.write(data)
    os.chmod(path, SECRET_MODE)


def init_keys(
    out: str | Path,
    vehicle: str,
    hosts: tuple[str, ...] = ("127.0.0.1", "localhost"),
    identities: tuple[str, ...] = IDENTITIES,
    force: bool = False,
    days: int = 825,
) -> KeySet:
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import NameOID

    keys = KeySet(Path(out))
    if keys.passwords.exists() and not force:
        raise KeyError_(f"{keys.directory}: keys exist already (use --force to replace them)")
    keys.directory.mkdir(parents=True, exist_ok=True)
    os.chmod(keys.directory, 0o700)

    passwords = {i: secrets.token_urlsafe(24) for i in identities}
    for identity, pw in passwords.items():
        _write_secret(keys.secret(identity), pw.encode() + b"\n")
    _write_secret(keys.passwords, "".join(f"{i}:{pw}\n" for i, pw in passwords.items()).encode())

    now = dt.datetime.now(dt.UTC)
    pem = serialization.Encoding.PEM
    private = serialization.PrivateFormat.PKCS8
    nocrypt = serialization.NoEncryption()

    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca_name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, f"seapick {vehicle} CA")])
    ca = (
        x509.CertificateBuilder()
        .subject_name(ca_name)
        .issuer_name(ca_name)
        .public_key(ca_key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - dt.timedelta(minutes=5))
        .not_valid_after(now + dt.timedelta(days=days))
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .sign(ca_key, hashes.SHA256())
    )
    _write_secret(keys.directory / "ca.key", ca_key.private_bytes(pem, private, nocrypt))
    keys.ca_cert.write_bytes(ca.public_bytes(pem))

    names: list[x509.GeneralName] = []
    for h in hosts:
        try:
            names.append(x509.IPAddress(ipaddress.ip_address(h)))
        except ValueError:
            names.append(x509.DNSName(h))
    router_key = ec.generate_private_key(ec.SECP256R1())
    router = (
        x509.CertificateBuilder()
        .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, f"{vehicle}-router")]))
        .issuer_name(ca_name)
        .public_key(router_key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - dt.timedelta(minutes=5))
        .not_valid_after(now + dt.timedelta(days=days))
        .add_extension(x509.SubjectAlternativeName(names), critical=False)
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .sign(ca_key, hashes.SHA256())
    )
    _write_secret(keys.router_key, router_key.private_bytes(pem, private, nocrypt))
    keys.router_cert.write_bytes(router.public_bytes(pem))
    return keys
