"""Statistics of a generated Couette wind file, as tabulated in docs/wind-couette.md.

    python benchmarks/couette_stats.py FILE.nc [--json OUT.json]

Prints the mean streamwise velocity, the rms of u, v, w, the Reynolds shear stress -<u'w'> and
the streamwise turbulence intensity at 10, 25 and 50 m (averages over x, y and time of the
output grid), Re_tau from the generator's wall-shear record, and the native-grid profiles.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from kitetow.wind.couette import couette_statistics


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("path", type=Path)
    ap.add_argument("--json", type=Path, default=None, help="also write every statistic here")
    a = ap.parse_args()
    st = couette_statistics(a.path)
    print(f"file {a.path}: Re = {st['Re']}, Re_tau = {st['Re_tau']:.1f}, {st['frames']} frames")
    print("| z [m] | U [m/s] | u_rms | v_rms | w_rms | -u'w' [m2/s2] | I_u |")
    print("|---|---|---|---|---|---|---|")
    for z, r in st["at"].items():
        print(
            f"| {z} | {r['U']:.2f} | {r['urms']:.2f} | {r['vrms']:.2f} | {r['wrms']:.2f} "
            f"| {r['minus_uw']:.3f} | {100 * r['intensity_u']:.1f} % |"
        )
    nat = st["native"]
    if nat is not None:
        print("\nnative Chebyshev grid (lower half):")
        print("| z [m] | U | u_rms | v_rms | w_rms | -u'w' |")
        print("|---|---|---|---|---|---|")
        for i, z in enumerate(nat["z_m"]):
            if z > 55.0:
                break
            print(
                f"| {z:.2f} | {nat['U_mps'][i]:.2f} | {nat['urms_mps'][i]:.2f} "
                f"| {nat['vrms_mps'][i]:.2f} | {nat['wrms_mps'][i]:.2f} | {-nat['uw_m2ps2'][i]:.3f} |"
            )
    if a.json is not None:
        a.json.write_text(json.dumps(st, indent=1))


if __name__ == "__main__":
    main()
