"""Certificates for the TLS links between the hosts of a deployment.

One certificate authority per deployment, made once (``dacs certs FILE``) and
copied to every machine with the deployment file; one certificate per host,
signed by it, naming the host's addresses (the IPs and DNS names of its
``tls/`` endpoints) so that a router connecting to it can check it is the one
the file names. The links are mutual TLS: each router shows its own host's
certificate and accepts only certificates of the same authority, so a machine
without the deployment's folder cannot join the routers' network at all.

The CA's private key is written too (``ca.key``): whoever holds it can add a
host. Keep it off the machines that do not need it; ``dacs up --host`` reads
only ``ca.pem`` and the host's own ``NAME.pem`` and ``NAME.key``.
"""
from __future__ import annotations

import datetime
import ipaddress
import os
from dataclasses import dataclass
from pathlib import Path

VALID_DAYS = 825  # the longest validity the common TLS stacks accept for a leaf certificate


class CertError(ValueError):
    """A certificate folder that cannot be used, named with what is missing."""


@dataclass(frozen=True)
class HostCert:
    """The files one host's router uses on its TLS links."""

    ca: Path  # the deployment's authority (root_ca_certificate)
    cert: Path  # this host's certificate (listen_certificate and connect_certificate)
    key: Path  # this host's private key


def host_files(folder: Path, host: str) -> HostCert:
    folder = Path(folder)
    return HostCert(folder / "ca.pem", folder / f"{host}.pem", folder / f"{host}.key")


def check_host_files(folder: Path, host: str) -> HostCert:
    """The host's files, or :class:`CertError` naming the first one missing."""
    f = host_files(folder, host)
    for p in (f.ca, f.cert, f.key):
        if not p.is_file():
            raise CertError(f"{p}: no such file; expected the folder made by 'dacs certs' with the CA (ca.pem) "
                            f"and host {host!r}'s certificate and key ({host}.pem, {host}.key)")
    return f


def _write(path: Path, data: bytes, private: bool) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600 if private else 0o644)
    with os.fdopen(fd, "wb") as fh:
        fh.write(data)


def make_certs(folder: Path, hosts: dict[str, list[str]]) -> list[Path]:
    """A CA and, for each host, a certificate for its addresses (IPs or DNS names);
    an existing CA in ``folder`` is reused, so a host added later joins the others.
    Returns the files written."""
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    now = datetime.datetime.now(datetime.timezone.utc) - datetime.timedelta(minutes=5)
    until = now + datetime.timedelta(days=VALID_DAYS)
    pem = serialization.Encoding.PEM
    written = []
    ca_pem, ca_key_pem = folder / "ca.pem", folder / "ca.key"
    if ca_pem.is_file() and ca_key_pem.is_file():
        ca_cert = x509.load_pem_x509_certificate(ca_pem.read_bytes())
        ca_key = serialization.load_pem_private_key(ca_key_pem.read_bytes(), None)
    else:
        ca_key = ec.generate_private_key(ec.SECP256R1())
        name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, f"dacs deployment CA {folder.resolve().name}")])
        ca_cert = (x509.CertificateBuilder().subject_name(name).issuer_name(name).public_key(ca_key.public_key())
                   .serial_number(x509.random_serial_number()).not_valid_before(now)
                   .not_valid_after(now + datetime.timedelta(days=10 * 365))
                   .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
                   .add_extension(x509.KeyUsage(False, False, False, False, False, True, True, False, False),
                                  critical=True)
                   .sign(ca_key, hashes.SHA256()))
        _write(ca_key_pem, ca_key.private_bytes(pem, serialization.PrivateFormat.PKCS8,
                                                serialization.NoEncryption()), private=True)
        _write(ca_pem, ca_cert.public_bytes(pem), private=False)
        written += [ca_pem, ca_key_pem]
    for host, addresses in hosts.items():
        sans: list = []
        for a in addresses:
            try:
                sans.append(x509.IPAddress(ipaddress.ip_address(a)))
            except ValueError:
                sans.append(x509.DNSName(a))
        key = ec.generate_private_key(ec.SECP256R1())
        cert = (x509.CertificateBuilder()
                .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, f"dacs host {host}")]))
                .issuer_name(ca_cert.subject).public_key(key.public_key())
                .serial_number(x509.random_serial_number()).not_valid_before(now).not_valid_after(until)
                .add_extension(x509.SubjectAlternativeName(sans), critical=False)
                .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
                .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH,
                                                      ExtendedKeyUsageOID.CLIENT_AUTH]), critical=False)
                .sign(ca_key, hashes.SHA256()))
        f = host_files(folder, host)
        _write(f.key, key.private_bytes(pem, serialization.PrivateFormat.PKCS8, serialization.NoEncryption()),
               private=True)
        _write(f.cert, cert.public_bytes(pem), private=False)
        written += [f.cert, f.key]
    return written
