"""The certificate authority of a multi-host deployment.

On one host every run makes its own CA and throws its key away once each
service's certificate is signed (``deploy/security/__init__.py``). Hosts of one
deployment must trust each other's routers, so there one CA per *deployment*
signs every host's credentials, once, on the operator's machine (``dacs certs
FILE``, :func:`deploy.run.hosts.make_bundles`): each host gets a folder with the
CA's certificate and its own members' credentials, and the CA's key is thrown
away, or kept only where it signed (``--keep-ca``, to sign again with the same CA).
A machine without a host's folder cannot join the hosts' network, nor any host's
loopback.

Whoever holds ``ca.key`` can add a member to the deployment: it is written 0600 in
a 0700 folder, and belongs on no host.
"""
from __future__ import annotations

import datetime
import os
from dataclasses import dataclass
from pathlib import Path

VALID_DAYS = 3 * 365


@dataclass(frozen=True)
class Authority:
    cert: Path  # ca.pem: every member's root_ca_certificate
    key: Path  # ca.key: signs each host's run credentials


def authority_files(folder: Path) -> Authority:
    folder = Path(folder)
    return Authority(folder / "ca.pem", folder / "ca.key")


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
