#!/usr/bin/env python3
"""Minimal gyrod client using only the Python standard library.

Connects to gyrod's Unix socket, checks the protocol version, starts a watch
and prints corrected rates with the bias and its sigma.

    python3 tools/examples/gyrod_client.py --socket /run/gyrod/gyrod.sock --count 10 --rate 5
"""
import argparse
import json
import socket
import sys


def lines(sock):
    """Yields the server's newline-delimited JSON objects."""
    buf = b""
    while True:
        chunk = sock.recv(65536)
        if not chunk:
            return
        buf += chunk
        while b"\n" in buf:
            line, buf = buf.split(b"\n", 1)
            if line:
                yield json.loads(line)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--socket", default="/run/gyrod/gyrod.sock")
    ap.add_argument("--count", type=int, default=0, help="stop after this many RATE lines (0: never)")
    ap.add_argument("--rate", type=float, default=0, help="decimate to this many lines per second")
    ap.add_argument("--device", default=None, help="only this device")
    args = ap.parse_args()

    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    sock.connect(args.socket)
    stream = lines(sock)
    version = next(stream)
    if version.get("class") != "VERSION" or version.get("proto") != 1:
        sys.exit(f"unexpected greeting: {version}")
    request = {"cmd": "watch"}
    if args.rate:
        request["rate"] = args.rate
    if args.device:
        request["device"] = args.device
    sock.sendall((json.dumps(request) + "\n").encode())

    seen = 0
    for msg in stream:
        cls = msg.get("class")
        if cls == "ERROR":
            print("error:", msg["message"], file=sys.stderr)
        if cls != "RATE":
            continue
        g, b, s = msg["gyro"], msg["bias"], msg["bias_sigma"]
        print(f"{msg['device']} {msg['state']:<13} seq={msg['seq']} "
              f"gyro=[{g[0]:+.5f} {g[1]:+.5f} {g[2]:+.5f}] rad/s "
              f"bias=[{b[0]*1e3:+.3f} {b[1]*1e3:+.3f} {b[2]*1e3:+.3f}] "
              f"+/-[{s[0]*1e3:.3f} {s[1]*1e3:.3f} {s[2]*1e3:.3f}] mrad/s", flush=True)
        seen += 1
        if args.count and seen >= args.count:
            return 0
    return 1


if __name__ == "__main__":
    sys.exit(main())
