"""The certificate authority of a multi-host deployment.

On one host every run makes its own CA and throws its key away once each
service's certificate is signed (``deploy/security/__init__.py``). Hosts of one
deployment must trust each other's routers, so there the run's credentials are
signed by one CA per *deployment* instead, made once (``dacs certs FILE``) and
copied with the deployment file to every machine: each host's supervisor signs
its own run's credentials with it (its router's certificate naming the host's
addresses), and the routers' links are mutual TLS against it. A machine without
the folder cannot join the hosts' network, nor any host's loopback.

Whoever holds ``ca.key`` can add a member to the deployment: keep the folder to
the deployment's machines (it is written 0700, the key 0600).
"""
from __future__ import annotations

import datetime
import os
from dataclasses import dataclass
from pathlib import Path

VALID_DAYS = 3 * 365


class CertError(ValueError):
    """A certificate folder that cannot be used, named with what is missing."""


@dataclass(frozen=True)
class Authority:
    cert: Path  # ca.pem: every member's root_ca_certificate
    key: Path  # ca.key: signs each host's run credentials


def authority_files(folder: Path) -> Authority:
    folder = Path(folder)
    return Authority(folder / "ca.pem", folder / "ca.key")


def check_authority(folder: Path) -> Authority:
    """The deployment's CA files in ``folder``, or :class:`CertError` naming the first missing
    or unreadable one."""
    a = authority_files(folder)
    for p in (a.cert, a.key):
        if not p.is_file():
            raise CertError(f"{p}: no such file; expected the folder made by 'dacs certs FILE' (ca.pem and "
                            f"ca.key), copied to this machine")
        if not os.access(p, os.R_OK):
            raise CertError(f"{p}: not readable by this user")
    return a


def _write(path: Path, data: bytes, private: bool) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600 if private else 0o644)
    with os.fdopen(fd, "wb") as fh:
        fh.write(data)


def make_authority(folder: Path, name: str) -> Authority:
    """A new CA for deployment ``name`` in ``folder``; an existing one there is kept
    (the hosts already running with it go on trusting each other)."""
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import NameOID

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    os.chmod(folder, 0o700)
    a = authority_files(folder)
    if a.cert.is_file() and a.key.is_file():
        return a
    now = datetime.datetime.now(datetime.timezone.utc) - datetime.timedelta(minutes=5)
    key = ec.generate_private_key(ec.SECP256R1())
    subject = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME,
                                            f"dacs deployment CA {name} {os.urandom(4).hex()}")])
    cert = (x509.CertificateBuilder().subject_name(subject).issuer_name(subject).public_key(key.public_key())
            .serial_number(x509.random_serial_number()).not_valid_before(now)
            .not_valid_after(now + datetime.timedelta(days=VALID_DAYS))
            .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
            .add_extension(x509.KeyUsage(digital_signature=True, key_cert_sign=True, crl_sign=True,
                                         content_commitment=False, key_encipherment=False, data_encipherment=False,
                                         key_agreement=False, encipher_only=False, decipher_only=False),
                           critical=True)
            .sign(key, hashes.SHA256()))
    pem = serialization.Encoding.PEM
    _write(a.key, key.private_bytes(pem, serialization.PrivateFormat.PKCS8, serialization.NoEncryption()),
           private=True)
    _write(a.cert, cert.public_bytes(pem), private=False)
    return a
