"""`swerve certs DIR --graph G [--extra NAME ...] [--days N]`: the credentials of a secure
launch (issue 14 item 3) -- a certificate authority (DIR/ca.pem, its key DIR/ca.key) and, per
identity, a certificate DIR/<name>.pem with its key DIR/<name>.key: each machine's router (its
machine name), each node (its node name), `monitor` (recording, echo, live view: may read
everything, publish nothing) and `operator` (`swerve stop`: the e-stop). The common name is the
identity (what the routers' access control matches, common/access.py); every certificate carries
the graph's endpoint hosts and loopback as subject alternative names, so a router's certificate
verifies under whichever of its addresses a peer dials.

A folder that already holds a CA made by this command keeps it and gets only the identities it
lacks (an `--extra` one added later is signed by the same CA); any other non-empty folder is
refused. Keys are ECDSA P-256 in PKCS#8, mode 0600."""

from __future__ import annotations

import datetime as dt
import ipaddress
import os
import re
from pathlib import Path

from ..common.errors import SwerveError
from .usage import OneLineParser, UsageError, command_line, one_line

NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,62}$")
DAYS_MAX = 3650


class CertError(SwerveError, ValueError):
    pass


def hosts_of(g) -> list[str]:
    """The graph's endpoint hosts (listen and connect of every machine; a wildcard listen
    address names no host) plus loopback, where each machine's own clients dial its router."""
    out = ["localhost", "127.0.0.1"]
    for m in g.machines.values():
        for e in (*m.listen, *m.connect):
            proto, _, rest = e.partition("/")
            if proto == "unixsock-stream":
                continue
            host = rest.split("#", 1)[0].rpartition(":")[0].strip("[]")
            if host and host not in ("0.0.0.0", "::") and host not in out:
                out.append(host)
    return out


def _san(hosts: list[str]):
    from cryptography import x509
    names = []
    for h in hosts:
        try:
            names.append(x509.IPAddress(ipaddress.ip_address(h)))
        except ValueError:
            names.append(x509.DNSName(h))
    return x509.SubjectAlternativeName(names)


def _write(path: Path, data: bytes, private: bool) -> None:
    tmp = path.with_name(path.name + ".tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600 if private else 0o644)
    with os.fdopen(fd, "wb") as f:
        f.write(data)
    tmp.replace(path)


def _key_pem(key) -> bytes:
    from cryptography.hazmat.primitives import serialization
    return key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                             serialization.NoEncryption())


def _load_ca(folder: Path):
    """(CA certificate, CA key) of a folder made by this command, or None if it has none."""
    from cryptography import x509
    from cryptography.hazmat.primitives import serialization
    pem, key = folder / "ca.pem", folder / "ca.key"
    if not (pem.is_file() and key.is_file()):
        return None
    try:
        return (x509.load_pem_x509_certificate(pem.read_bytes()),
                serialization.load_pem_private_key(key.read_bytes(), None))
    except (ValueError, TypeError, OSError) as exc:
        raise CertError(f"{folder}: ca.pem/ca.key are not a readable CA ({exc})") from None


def _new_ca(days: int):
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import NameOID
    key = ec.generate_private_key(ec.SECP256R1())
    name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "swerve-ca")])
    now = dt.datetime.now(dt.timezone.utc)
    cert = (x509.CertificateBuilder().subject_name(name).issuer_name(name)
            .public_key(key.public_key()).serial_number(x509.random_serial_number())
            .not_valid_before(now - dt.timedelta(minutes=5))
            .not_valid_after(now + dt.timedelta(days=days))
            .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
            .add_extension(x509.KeyUsage(digital_signature=True, key_cert_sign=True, crl_sign=True,
                                         content_commitment=False, key_encipherment=False,
                                         data_encipherment=False, key_agreement=False,
                                         encipher_only=False, decipher_only=False), critical=True)
            .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()),
                           critical=False)
            .sign(key, hashes.SHA256()))
    return cert, key


def issue(ca_cert, ca_key, name: str, hosts: list[str], days: int):
    """(certificate, key) of identity `name` signed by the CA: CN = name, SANs = hosts, usable
    as a TLS server (a router's listen side) and client (every connect side, mutual TLS)."""
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID
    key = ec.generate_private_key(ec.SECP256R1())
    now = dt.datetime.now(dt.timezone.utc)
    cert = (x509.CertificateBuilder()
            .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, name)]))
            .issuer_name(ca_cert.subject).public_key(key.public_key())
            .serial_number(x509.random_serial_number())
            .not_valid_before(now - dt.timedelta(minutes=5))
            .not_valid_after(min(now + dt.timedelta(days=days), ca_cert.not_valid_after_utc))
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
            .add_extension(x509.KeyUsage(digital_signature=True, key_cert_sign=False,
                                         crl_sign=False, content_commitment=False,
                                         key_encipherment=False, data_encipherment=False,
                                         key_agreement=False, encipher_only=False,
                                         decipher_only=False), critical=True)
            .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH,
                                                  ExtendedKeyUsageOID.CLIENT_AUTH]),
                           critical=False)
            .add_extension(_san(hosts), critical=False)
            .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()),
                           critical=False)
            .add_extension(x509.AuthorityKeyIdentifier.from_issuer_public_key(
                ca_key.public_key()), critical=False)
            .sign(ca_key, hashes.SHA256()))
    return cert, key


def make_certs(folder: Path, g, extra: tuple = (), days: int = 365) -> dict:
    """Write the CA (unless the folder has one) and every identity's credentials the folder
    lacks; returns {"ca": "new"|"kept", "written": [names], "kept": [names], "hosts": [...]}."""
    from cryptography.hazmat.primitives import serialization

    from ..common.access import identities
    names = identities(g, extra)
    hosts = hosts_of(g)
    folder.mkdir(parents=True, exist_ok=True)
    loaded = _load_ca(folder)
    if loaded is None:
        ca_cert, ca_key = _new_ca(days)
        _write(folder / "ca.key", _key_pem(ca_key), True)
        _write(folder / "ca.pem", ca_cert.public_bytes(serialization.Encoding.PEM), False)
    else:
        ca_cert, ca_key = loaded
    written, kept = [], []
    for n in names:
        if (folder / f"{n}.pem").is_file() and (folder / f"{n}.key").is_file():
            kept.append(n)
            continue
        cert, key = issue(ca_cert, ca_key, n, hosts, days)
        _write(folder / f"{n}.key", _key_pem(key), True)
        _write(folder / f"{n}.pem", cert.public_bytes(serialization.Encoding.PEM), False)
        written.append(n)
    return {"ca": "new" if loaded is None else "kept", "written": written, "kept": kept,
            "hosts": hosts}


def check_folder(folder: Path) -> None:
    """DIR must be new, empty, or one this command made (it has ca.pem and ca.key)."""
    if folder.exists() and not folder.is_dir():
        raise UsageError(f"{folder} is not a folder")
    if folder.is_dir():
        if any(folder.iterdir()) and not ((folder / "ca.pem").is_file()
                                          and (folder / "ca.key").is_file()):
            raise UsageError(f"{folder} is not empty and holds no ca.pem/ca.key of `swerve "
                             f"certs`; give a new or empty folder")
        if not os.access(folder, os.W_OK):
            raise UsageError(f"{folder} is not writable")
    else:
        parent = folder.resolve().parent
        while not parent.exists():
            parent = parent.parent
        if not os.access(parent, os.W_OK):
            raise UsageError(f"cannot create {folder}: {parent} is not writable")


def parser() -> OneLineParser:
    ap = OneLineParser(prog="swerve certs",
                       description="A CA and per-identity mutual-TLS credentials for "
                       "`swerve run/launch/stop --secure DIR`, from a launch graph.")
    ap.add_argument("dir", type=Path, help="a new or empty folder, or one made by swerve certs "
                    "(its CA is kept, missing identities added)")
    ap.add_argument("--graph", required=True,
                    help="the launch graph: a file or a shipped graph's name")
    ap.add_argument("--extra", action="append", default=[], metavar="NAME",
                    help="one more identity, read-only like the monitor (repeatable)")
    ap.add_argument("--days", type=int, default=365,
                    help=f"validity of the certificates, 1..{DAYS_MAX} days")
    return ap


def main(argv: list[str]) -> int:
    a = parser().parse_args(argv)
    if not 1 <= a.days <= DAYS_MAX:
        raise UsageError(f"--days {a.days} is out of range [1, {DAYS_MAX}]")
    for n in a.extra:
        if not NAME.match(n) or n == "ca":
            raise UsageError(f"--extra {n!r} is not an identity name (letters, digits, . _ -; "
                             f"not 'ca')")
    from .graph_loader import find_graph, load_graph
    g = load_graph(find_graph(a.graph))
    check_folder(a.dir)
    from ..common.access import identities
    identities(g, tuple(a.extra))  # duplicate names: one line before any file is written
    res = make_certs(a.dir, g, tuple(a.extra), a.days)
    print(f"certs in {a.dir}: CA {res['ca']}, {len(res['written'])} identities written"
          + (f" ({', '.join(res['written'])})" if res["written"] else "")
          + (f", {len(res['kept'])} kept" if res["kept"] else "")
          + f"; SANs {', '.join(res['hosts'])}")
    return 0


def dispatch(argv: list[str] | None) -> int | None:
    """`swerve certs ...` (services/cli's self-parsing subcommands); None for another command."""
    if (argv := command_line(argv, "certs")) is None:
        return None
    return one_line(lambda: main(argv[1:]))
