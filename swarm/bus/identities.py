"""A run's identities: its CA and one key and certificate per process.

The CA is made for this run alone and its key is never written down, so nobody
can issue another identity afterwards (:mod:`swarm.bus.security` says how the
identities are used). A module of its own because only ``--secure`` and
``swarm secrets`` make identities: importing ``cryptography`` takes about 60 ms,
which every other command, and the nodes' forkserver, would pay.
"""

from __future__ import annotations

import datetime
import ipaddress
import os
import shutil
import tempfile
from collections.abc import Sequence
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from swarm.bus.security import CA_FILE, ROUTER, Identity, check_names, identity, write_private

#: Certificates are valid this long by default (days): longer than any run or sweep;
#: the CA is thrown away with its run anyway.
DAYS = 7
#: Allowed clock skew between the processes: certificates start this early (s).
SKEW_S = 300


def make_identities(secrets_dir: Path, names: Sequence[str],
                    hosts: Sequence[str] = ("127.0.0.1", "localhost"),
                    days: int = DAYS) -> dict[str, Identity]:
    """Make the run's CA and one identity per name plus the router's; write them.

    ``secrets_dir`` must not exist (or be empty): it is filled in a temporary
    folder beside it (mode 0700, every file 0600) and renamed into place at the
    end, so a failure leaves nothing behind. ``hosts`` go into every
    certificate's subject alternative names (IP addresses as IP, the rest as
    DNS names); a client checks the router's against its endpoint's host.
    The CA key stays in memory only. Returns the identities by name, the
    router's (:data:`ROUTER`) included.
    """
    secrets_dir = Path(secrets_dir)
    check_names(names)
    if secrets_dir.exists() and any(secrets_dir.iterdir()):
        raise FileExistsError(f"{secrets_dir}: not empty; identities are made once per run")
    secrets_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=secrets_dir.parent, prefix=f".{secrets_dir.name}."))
    try:
        ca_key, ca_cert = _make_ca(days)
        write_private(tmp / CA_FILE, ca_cert.public_bytes(serialization.Encoding.PEM))
        for name in [ROUTER, *names]:
            key, cert = _make_leaf(name, ca_key, ca_cert, hosts, days, server=name == ROUTER)
            write_private(tmp / f"{name}.key", key)
            write_private(tmp / f"{name}.pem", cert)
        if secrets_dir.exists():
            secrets_dir.rmdir()
        os.rename(tmp, secrets_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return {n: identity(secrets_dir, n) for n in [ROUTER, *names]}


def _validity(days: int) -> tuple[datetime.datetime, datetime.datetime]:
    now = datetime.datetime.now(datetime.UTC)
    return now - datetime.timedelta(seconds=SKEW_S), now + datetime.timedelta(days=days)


def _make_ca(days: int) -> tuple[ec.EllipticCurvePrivateKey, x509.Certificate]:
    key = ec.generate_private_key(ec.SECP256R1())
    name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME,
                                         f"swarm run CA {os.urandom(4).hex()}")])
    start, end = _validity(days)
    ski = x509.SubjectKeyIdentifier.from_public_key(key.public_key())
    cert = (x509.CertificateBuilder().subject_name(name).issuer_name(name)
            .public_key(key.public_key()).serial_number(x509.random_serial_number())
            .not_valid_before(start).not_valid_after(end)
            .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
            .add_extension(x509.KeyUsage(digital_signature=False, content_commitment=False,
                                         key_encipherment=False, data_encipherment=False,
                                         key_agreement=False, key_cert_sign=True,
                                         crl_sign=True, encipher_only=False,
                                         decipher_only=False), critical=True)
            .add_extension(ski, critical=False)
            .sign(key, hashes.SHA256()))
    return key, cert


def _san(hosts: Sequence[str]) -> x509.SubjectAlternativeName:
    entries: list[x509.GeneralName] = []
    for host in hosts:
        try:
            entries.append(x509.IPAddress(ipaddress.ip_address(host)))
        except ValueError:
            entries.append(x509.DNSName(host))
    return x509.SubjectAlternativeName(entries)


def _make_leaf(name: str, ca_key: ec.EllipticCurvePrivateKey, ca_cert: x509.Certificate,
               hosts: Sequence[str], days: int, server: bool) -> tuple[bytes, bytes]:
    """A key (PKCS#8 PEM) and a certificate (PEM): the router's for TLS servers only,
    a process's for TLS clients only, so no process can pose as the router."""
    key = ec.generate_private_key(ec.SECP256R1())
    start, end = _validity(days)
    usage = ExtendedKeyUsageOID.SERVER_AUTH if server else ExtendedKeyUsageOID.CLIENT_AUTH
    ca_ski = ca_cert.extensions.get_extension_for_class(x509.SubjectKeyIdentifier).value
    cert = (x509.CertificateBuilder()
            .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, name)]))
            .issuer_name(ca_cert.subject).public_key(key.public_key())
            .serial_number(x509.random_serial_number())
            .not_valid_before(start).not_valid_after(end)
            .add_extension(_san(hosts), critical=False)
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
            .add_extension(x509.KeyUsage(digital_signature=True, content_commitment=False,
                                         key_encipherment=False, data_encipherment=False,
                                         key_agreement=False, key_cert_sign=False,
                                         crl_sign=False, encipher_only=False,
                                         decipher_only=False), critical=True)
            .add_extension(x509.ExtendedKeyUsage([usage]), critical=False)
            .add_extension(x509.AuthorityKeyIdentifier.from_issuer_subject_key_identifier(
                ca_ski), critical=False)
            .sign(ca_key, hashes.SHA256()))
    key_pem = key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                                serialization.NoEncryption())
    return key_pem, cert.public_bytes(serialization.Encoding.PEM)
