"""Where a callback may connect: the target check, after DNS resolution, on every attempt.

A callback URL is the client's, so it must not be turned on the service's own network:
every address the host resolves to is checked, and one refused address refuses the host
(a name that resolves to a public and a private address is refused). Refused unless the
operator's allow-list (``PRINTPREP_CALLBACK_ALLOW``: CIDRs, addresses or host names) names
them: loopback, link-local, private, multicast, unspecified, reserved, and the cloud
metadata addresses (169.254.169.254, fd00:ec2::254). IPv4 spelled in decimal, octal or hex
(``2130706433``, ``0177.0.0.1``, ``0x7f000001``) is normalised by the resolver
(``getaddrinfo``) before the check. The caller connects to the checked address itself
(:attr:`Target.address`), never to the name again, so DNS rebinding cannot swap it.
"""

from __future__ import annotations

import ipaddress
import socket
from collections.abc import Callable, Iterable
from dataclasses import dataclass

IPAddress = ipaddress.IPv4Address | ipaddress.IPv6Address
IPNetwork = ipaddress.IPv4Network | ipaddress.IPv6Network
Resolver = Callable[[str, int], list[str]]

METADATA_ADDRESSES: frozenset[IPAddress] = frozenset(
    {ipaddress.ip_address("169.254.169.254"), ipaddress.ip_address("fd00:ec2::254")})


class AddressRefused(Exception):
    """The host resolves to an address the policy refuses (or does not resolve)."""


def system_resolver(host: str, port: int) -> list[str]:
    """Every address ``host`` resolves to (the C library's parser: decimal/octal/hex IPv4 too)."""
    infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM, proto=socket.IPPROTO_TCP)
    return [str(info[4][0]) for info in infos]


def _refused_kind(addr: IPAddress) -> str | None:
    if isinstance(addr, ipaddress.IPv6Address) and addr.ipv4_mapped is not None:
        return _refused_kind(addr.ipv4_mapped)
    if addr in METADATA_ADDRESSES:
        return "metadata"
    for kind in ("loopback", "link_local", "private", "multicast", "unspecified", "reserved"):
        if getattr(addr, f"is_{kind}"):
            return kind
    if not addr.is_global:  # shared address space (100.64/10), documentation ranges, …
        return "not global"
    return None


@dataclass(frozen=True)
class Target:
    host: str
    port: int
    address: str  # the checked address to connect to


@dataclass(frozen=True)
class AddressPolicy:
    allow_networks: tuple[IPNetwork, ...] = ()
    allow_hosts: frozenset[str] = frozenset()

    @classmethod
    def from_entries(cls, entries: Iterable[str]) -> AddressPolicy:
        """``10.0.0.0/8``, ``127.0.0.1``, ``::1`` or a host name (matched case-insensitively)."""
        networks: list[IPNetwork] = []
        hosts: set[str] = set()
        for entry in (e.strip() for e in entries):
            if not entry:
                continue
            try:
                networks.append(ipaddress.ip_network(entry, strict=False))
            except ValueError:
                hosts.add(entry.lower().rstrip("."))
        return cls(tuple(networks), frozenset(hosts))

    def permits(self, address: str, host: str | None = None) -> bool:
        addr = ipaddress.ip_address(address.split("%", 1)[0])
        if host is not None and host.lower().rstrip(".") in self.allow_hosts:
            return True
        if any(addr in net for net in self.allow_networks):
            return True
        if isinstance(addr, ipaddress.IPv6Address) and addr.ipv4_mapped is not None:
            if any(addr.ipv4_mapped in net for net in self.allow_networks):
                return True
        return _refused_kind(addr) is None

    def resolve(self, host: str, port: int, resolver: Resolver = system_resolver) -> Target:
        """The address to connect to; :class:`AddressRefused` if any address is refused."""
        try:
            addresses = resolver(host.strip("[]"), port)
        except (OSError, UnicodeError) as exc:
            raise AddressRefused("the host does not resolve") from exc
        if not addresses:
            raise AddressRefused("the host does not resolve")
        for address in addresses:
            if not self.permits(address, host.strip("[]")):
                raise AddressRefused("refused by address policy")
        return Target(host=host, port=port, address=addresses[0])
