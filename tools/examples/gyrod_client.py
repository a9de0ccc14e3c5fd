#!/usr/bin/env python3
"""Watch gyrod's corrected rates with the bias and its sigma (python3-gyrod).

Connects to gyrod's Unix socket, waits until the devices are calibrated if
asked, and prints the rates:

    python3 tools/examples/gyrod_client.py --socket /run/gyrod/gyrod.sock --count 10 --rate 5
"""
import argparse
import os
import sys

try:
    import gyrod
except ImportError:  # from the source tree, before python3-gyrod is installed
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "daemon", "python"))
    import gyrod


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--socket", default=gyrod.DEFAULT_SOCKET)
    ap.add_argument("--count", type=int, default=0, help="stop after this many rates (0: never)")
    ap.add_argument("--rate", type=float, default=0, help="average to this many rates per second (0: every sample)")
    ap.add_argument("--device", default=None, help="only this device")
    ap.add_argument("--binary", action="store_true", help="binary records (for high rates)")
    ap.add_argument("--wait", type=float, default=0, help="first wait this long (s) until calibrated")
    args = ap.parse_args()

    try:
        with gyrod.Client(args.socket) as client:
            if args.wait:
                client.wait_calibrated(timeout=args.wait, device=args.device)
            seen = 0
            for rec in client.watch(rate=args.rate, binary=args.binary, device=args.device):
                if isinstance(rec, gyrod.DeviceEvent):
                    print(f"--- {rec.device}: {rec.state} ({rec.message})", flush=True)
                    continue
                g, b, s = rec.gyro, rec.bias, rec.bias_sigma
                print(f"{rec.device} {rec.state:<13} seq={rec.seq} "
                      f"gyro=[{g[0]:+.5f} {g[1]:+.5f} {g[2]:+.5f}] rad/s "
                      f"bias=[{b[0]*1e3:+.3f} {b[1]*1e3:+.3f} {b[2]*1e3:+.3f}] "
                      f"+/-[{s[0]*1e3:.3f} {s[1]*1e3:.3f} {s[2]*1e3:.3f}] mrad/s", flush=True)
                seen += 1
                if args.count and seen >= args.count:
                    return 0
    except gyrod.GyrodError as e:
        print(f"gyrod_client: {e}", file=sys.stderr)
        return 2
    return 1


if __name__ == "__main__":
    sys.exit(main())
