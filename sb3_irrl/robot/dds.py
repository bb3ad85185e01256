"""Loopback-only DDS for tests and demos: a Fast DDS profile, the environment variables, a private network namespace.

DDS discovers peers by multicast on every interface unless told otherwise. For tests and the simulated-robot
demo everything must stay on 127.0.0.1:

* :func:`loopback_profile_xml`: a Fast DDS (2.x, the Jazzy wheels) profile with one UDPv4 transport limited to
  127.0.0.1, the built-in transports (UDP on every interface and shared memory, which would cross network
  namespaces through ``/dev/shm``) off, and unicast-only discovery: metatraffic locators on 127.0.0.1 and an
  explicit initial-peer list of the well-known unicast ports of the domain (no multicast locator at all);
* :func:`loopback_environment`: writes it and returns ``FASTRTPS_DEFAULT_PROFILES_FILE`` (Fast DDS 2.x reads this
  name) and ``FASTDDS_DEFAULT_PROFILES_FILE`` (3.x), ``RMW_IMPLEMENTATION`` and a ``ROS_DOMAIN_ID`` of its own;
* ``unshare -n python -m sb3_irrl.robot.dds exec -- CMD ...`` runs ``CMD`` in a private network namespace:
  brings ``lo`` up, refuses to go on unless ``lo`` is the only interface, sets the variables, execs ``CMD``.
"""

from __future__ import annotations

import argparse
import fcntl
import os
import socket
import struct
import sys
import tempfile
from collections.abc import Sequence

__all__ = ["bring_loopback_up", "interfaces", "loopback_environment", "loopback_profile_xml", "main"]

#: Fast DDS well-known ports (RTPS spec): PB + DG * domain + d1 + PG * participant (unicast metatraffic)
_PB, _DG, _PG, _D1 = 7400, 250, 2, 10


def loopback_profile_xml(domain_id: int, max_participants: int = 32) -> str:
    """A Fast DDS default participant profile that talks over 127.0.0.1 only, without multicast or shared memory.

    :param domain_id: the ROS domain id (fixes the discovery ports)
    :param max_participants: initial peers listed (participant ids ``0..max_participants-1`` on 127.0.0.1);
        one rclpy process is one participant
    """
    if not 0 <= domain_id <= 232:
        raise ValueError(f"domain_id must be in 0..232 (Fast DDS port range), got {domain_id}")
    ports = [_PB + _DG * domain_id + _D1 + _PG * i for i in range(max_participants)]
    peers = "\n".join(
        f"          <locator><udpv4><address>127.0.0.1</address><port>{port}</port></udpv4></locator>" for port in ports
    )
    return f"""<?xml version="1.0" encoding="UTF-8" ?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>sb3_irrl_loopback_udp</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList><address>127.0.0.1</address></interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="sb3_irrl_loopback_only" is_default_profile="true">
    <rtps>
      <userTransports><transport_id>sb3_irrl_loopback_udp</transport_id></userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
      <defaultUnicastLocatorList>
        <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
      </defaultUnicastLocatorList>
      <builtin>
        <metatrafficUnicastLocatorList>
          <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
        </metatrafficUnicastLocatorList>
        <initialPeersList>
{peers}
        </initialPeersList>
      </builtin>
    </rtps>
  </participant>
</profiles>
"""


def loopback_environment(directory: str | None = None, domain_id: int | None = None) -> dict[str, str]:
    """Write the loopback profile into ``directory`` and return the environment variables that select it.

    :param directory: where to write ``fastdds_loopback.xml`` (None: a new temporary directory)
    :param domain_id: ROS domain id (None: one derived from the process id, in 101..200)
    :return: variables to add to a child's environment
    """
    if domain_id is None:
        domain_id = 101 + os.getpid() % 100
    directory = directory or tempfile.mkdtemp(prefix="sb3_irrl_dds_")
    path = os.path.join(directory, "fastdds_loopback.xml")
    with open(path, "w", encoding="utf-8") as handle:
        handle.write(loopback_profile_xml(domain_id))
    return {
        "FASTRTPS_DEFAULT_PROFILES_FILE": path,
        "FASTDDS_DEFAULT_PROFILES_FILE": path,
        "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp",
        "ROS_DOMAIN_ID": str(domain_id),
    }


def interfaces() -> list[str]:
    """Names of the network interfaces of this process' network namespace."""
    return [name for _, name in socket.if_nameindex()]


def bring_loopback_up() -> None:
    """Set ``lo`` up in the current network namespace (``ip link set lo up`` through an ioctl; needs CAP_NET_ADMIN)."""
    siocgifflags, siocsifflags, iff_up = 0x8913, 0x8914, 0x1
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        request = struct.pack("16sh", b"lo", 0)
        flags = struct.unpack("16sh", fcntl.ioctl(sock, siocgifflags, request)[:18])[1]
        if not flags & iff_up:
            fcntl.ioctl(sock, siocsifflags, struct.pack("16sh", b"lo", flags | iff_up))


def main(argv: Sequence[str] | None = None) -> int:
    """``exec [--domain N] -- CMD ...`` (inside ``unshare -n``) or ``profile [--domain N]`` (print the XML)."""
    parser = argparse.ArgumentParser(description="loopback-only DDS set-up")
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("exec", help="inside a fresh network namespace: lo up, check, loopback DDS, exec CMD")
    run.add_argument("--domain", type=int, default=None)
    run.add_argument("cmd", nargs=argparse.REMAINDER)
    prof = sub.add_parser("profile", help="print the Fast DDS profile")
    prof.add_argument("--domain", type=int, default=0)
    args = parser.parse_args(argv)
    if args.command == "profile":
        sys.stdout.write(loopback_profile_xml(args.domain))
        return 0
    cmd = args.cmd[1:] if args.cmd[:1] == ["--"] else args.cmd
    if not cmd:
        parser.error("exec needs a command after --")
    bring_loopback_up()
    names = interfaces()
    if names != ["lo"]:
        sys.stderr.write(f"refusing to run: interfaces {names}, expected only 'lo' (run under `unshare -n`)\n")
        return 3
    env = dict(os.environ)
    env.update(loopback_environment(domain_id=args.domain))
    env["SB3_IRRL_NETNS"] = "1"
    os.execvpe(cmd[0], cmd, env)
    return 0  # pragma: no cover


if __name__ == "__main__":
    sys.exit(main())
