#!/bin/bash
# Texture benchmarks of issue 14 (docs/BENCHMARKS.md, "Texture encoding"):
#   1. one large texture against the thread count (RAYON_NUM_THREADS=1 against the default),
#      each run into a fresh cache folder (no texture cache hits), packs compared byte for byte;
#   2. the texture cache: two scenes sharing the textures, cold, then re-cooked after an edit;
#   3. `cooker textures` of the scene (seconds, MP/s and PSNR per quality level).
# The scene is the corpus's ColladaXna APC model with its colour map replaced by a generated
# 2048² RGB PNG (value noise, sine bands and a checker of XOR patterns) and its 1024² normal map.
# Usage: [Q=fast] [SKIP_REPORT=1] cooker/benches/textures.sh [WORKDIR]   (from the workspace root, after
#        cargo build --release -p shadelab-cooker; ../shared/corpus beside the checkout)
set -euo pipefail
ROOT=$(pwd)
COOKER=$ROOT/target/release/cooker
W=${1:-target/bench-data/textures}
mkdir -p "$W/apc" "$W/share"
W=$(cd "$W" && pwd)
APC="$ROOT/../shared/corpus/ColladaXna/ColladaXna Standard Sample/ColladaXna Standard SampleContent/APC"
cp "$APC/apc-model.dae" "$APC/apc_normal.png" "$W/apc/"
chmod u+w "$W/apc/"*
[ -f "$W/apc/apc.jpg" ] || python3 - "$W/apc/apc.jpg" <<'PY'
import math, random, struct, sys, zlib
W = H = 2048
random.seed(1)
G = 64
grid = [[random.random() for _ in range(G + 1)] for _ in range(G + 1)]
rows = []
for y in range(H):
    row = bytearray([0])
    gy = y * G / H; iy = int(gy); fy = gy - iy
    for x in range(W):
        gx = x * G / W; ix = int(gx); fx = gx - ix
        a, b = grid[iy][ix], grid[iy][ix + 1]
        c, d = grid[iy + 1][ix], grid[iy + 1][ix + 1]
        n = (a * (1 - fx) + b * fx) * (1 - fy) + (c * (1 - fx) + d * fx) * fy
        r = int(255 * n)
        g = int(128 + 100 * math.sin(x * 0.013) * math.cos(y * 0.011))
        bl = (x ^ y) & 0xff if (x // 128 + y // 128) % 2 == 0 else int(200 * n)
        row += bytes((r, g, bl))
    rows.append(bytes(row))
def chunk(t, d):
    return struct.pack('>I', len(d)) + t + d + struct.pack('>I', zlib.crc32(t + d) & 0xffffffff)
png = b'\x89PNG\r\n\x1a\n' + chunk(b'IHDR', struct.pack('>IIBBBBB', W, H, 8, 2, 0, 0, 0))
png += chunk(b'IDAT', zlib.compress(b''.join(rows), 6)) + chunk(b'IEND', b'')
open(sys.argv[1], 'wb').write(png)
PY
cd "$W"
Q=${Q:-fast}
echo "== one 2048² texture at $Q against the thread count (load $(cut -d' ' -f1-3 /proc/loadavg))"
for rep in 1 2; do
  for t in 1 2; do
    rm -rf "out.$t"
    s=$( { RAYON_NUM_THREADS=$t /usr/bin/time -f "%e s wall, %U s user" "$COOKER" build apc --out "out.$t" -q --texture-quality "$Q" --timings > "tim.$t"; } 2>&1 | tail -1)
    echo "run $rep, RAYON_NUM_THREADS=$t: $s; textures stage $(grep '^textures ' "tim.$t" | awk '{print $2}') ms"
  done
done
cmp out.1/*.pack out.2/*.pack && echo "packs of 1 and 2 threads identical"
echo "== texture cache: two scenes sharing the textures"
cp apc/apc.jpg apc/apc_normal.png share/
cp apc/apc-model.dae share/a.dae; cp apc/apc-model.dae share/b.dae
rm -rf cache
/usr/bin/time -f "cold: %e s wall, %U s user" "$COOKER" build share --out cache -q --texture-quality "$Q" 2>&1
sed -i 's#</COLLADA>#<!-- edited -->\n</COLLADA>#' share/a.dae
/usr/bin/time -f "after editing a.dae: %e s wall, %U s user" "$COOKER" build share --out cache -q --texture-quality "$Q" 2>&1
[ -n "${SKIP_REPORT:-}" ] && exit 0
echo "== cooker textures"
"$COOKER" textures apc
