"""A self-signed certificate for the first run, so a browser on another machine can sign in.

Off loopback the login cookie is ``Secure``: over plain http the browser drops it. With
``CDPR_TLS=self_signed`` the console makes a certificate once, in ``data_dir/tls/``
(``cert.pem``, and ``key.pem`` with mode 0600), for this machine's name, ``localhost``,
the loopback addresses and the address it listens on, valid ``VALID_DAYS``. The browser
warns once about an unknown issuer; the operator compares the fingerprint printed at
start with the one it shows. A plant CA's certificate goes in ``CDPR_TLS_CERTFILE`` and
``CDPR_TLS_KEYFILE`` instead.
"""

from __future__ import annotations

import datetime
import ipaddress
import os
import socket
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

VALID_DAYS = 825  # the longest a browser accepts for a server certificate
CERT_NAME = "cert.pem"
KEY_NAME = "key.pem"


def _names(listen_host: str) -> list[x509.GeneralName]:
    dns = {"localhost", socket.gethostname()}
    ips = {"127.0.0.1", "::1"}
    for host in (listen_host, socket.getfqdn()):
        try:
            ipaddress.ip_address(host)
        except ValueError:
            if host and host not in ("0.0.0.0", "::"):
                dns.add(host)
        else:
            if host not in ("0.0.0.0", "::"):
                ips.add(host)
    names: list[x509.GeneralName] = [x509.DNSName(d) for d in sorted(dns)]
    names += [x509.IPAddress(ipaddress.ip_address(i)) for i in sorted(ips)]
    return names


def fingerprint_sha256(cert_path: Path) -> str:
    cert = x509.load_pem_x509_certificate(cert_path.read_bytes())
    return cert.fingerprint(hashes.SHA256()).hex(":").upper()


def self_signed_certificate(data_dir: Path, listen_host: str) -> tuple[Path, Path]:
    """``(cert, key)`` in ``data_dir/tls/``, made now when they are not there yet."""
    folder = data_dir / "tls"
    cert_path, key_path = folder / CERT_NAME, folder / KEY_NAME
    if cert_path.is_file() and key_path.is_file():
        os.chmod(key_path, 0o600)
        return cert_path, key_path
    folder.mkdir(parents=True, exist_ok=True)
    key = ec.generate_private_key(ec.SECP256R1())
    name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "cdpr console (self-signed)")])
    now = datetime.datetime.now(datetime.UTC)
    cert = (
        x509.CertificateBuilder()
        .subject_name(name)
        .issuer_name(name)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - datetime.timedelta(minutes=5))
        .not_valid_after(now + datetime.timedelta(days=VALID_DAYS))
        .add_extension(x509.SubjectAlternativeName(_names(listen_host)), critical=False)
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH]), critical=False)
        .sign(key, hashes.SHA256())
    )
    key_bytes = key.private_bytes(
        serialization.Encoding.PEM,
        serialization.PrivateFormat.PKCS8,
        serialization.NoEncryption(),
    )
    fd = os.open(key_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "wb") as handle:
        handle.write(key_bytes)
    cert_path.write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    return cert_path, key_path
